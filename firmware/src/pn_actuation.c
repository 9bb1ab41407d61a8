/* pn_actuation.c: dead-zone and knee compensation, command limits (emulator/firmware/actuation.py). */
#include "pn_board_parts.h"

/* round_pwm(pn_deadzone_map(u, dz)) for a whole-count command u. */
int32_t pn_deadzone_map(int32_t u, int32_t dz)
{
    int32_t mag = u < 0 ? -u : u;
    int32_t duty;
    if (u == 0) {
        return 0;
    }
    duty = pn_round_ratio(dz * PN_PWM_MAX + mag * (PN_PWM_MAX - dz), PN_PWM_MAX);
    return u < 0 ? -duty : duty;
}

/* round_pwm(pn_knee_map(u, dz, uk, pk)) for a whole-count command u. */
int32_t pn_knee_map(int32_t u, int32_t dz, int32_t uk, int32_t pk)
{
    int32_t mag = u < 0 ? -u : u;
    int32_t duty;
    if (uk <= 0) {
        return pn_deadzone_map(u, dz);
    }
    if (u == 0) {
        return 0;
    }
    if (mag <= uk) {
        duty = pn_round_ratio(dz * uk + mag * (pk - dz), uk);
    } else {
        duty = pn_round_ratio(pk * (PN_PWM_MAX - uk) + (mag - uk) * (PN_PWM_MAX - pk), PN_PWM_MAX - uk);
    }
    return u < 0 ? -duty : duty;
}

/* The command whose map is |duty| as the fraction num / den, signed. Every term is a product of two PWM
 * counts (at most 2 x 255^2 for |duty| <= 255), so 32 bits hold it exactly and the 64-bit arithmetic (its
 * code and its stack) stays out of the write's path. */
static void unmap32(int32_t duty, int32_t dz, int32_t uk, int32_t pk, int32_t *num, int32_t *den)
{
    int32_t mag = duty < 0 ? -duty : duty;
    if (mag <= dz) {
        *num = 0;
        *den = 1;
        return;
    }
    if (uk <= 0) {
        *num = (mag - dz) * PN_PWM_MAX;
        *den = PN_PWM_MAX - dz;
    } else if (mag <= pk) {
        *num = (mag - dz) * uk;
        *den = pk - dz;
    } else {
        *num = uk * (PN_PWM_MAX - pk) + (mag - pk) * (PN_PWM_MAX - uk);
        *den = PN_PWM_MAX - pk;
    }
    if (duty < 0) {
        *num = -*num;
    }
}

/* deadzone_unmap, knee_unmap as num / den (the bumpless entry scales them further in 64 bits). */
void pn_unmap(int32_t duty, int32_t dz, int32_t uk, int32_t pk, int64_t *num, int64_t *den)
{
    int32_t n;
    int32_t d;
    unmap32(duty, dz, uk, pk, &n, &d);
    *num = n;
    *den = d;
}

/* floor of the unmapped PWM limit: the largest whole command whose duty stays within the limit. */
int32_t pn_command_limit(int32_t pwm_limit, int32_t dz, int32_t uk, int32_t pk)
{
    int32_t num;
    int32_t den;
    unmap32(pwm_limit, dz, uk, pk, &num, &den);
    return num / den;
}

uint8_t pn_knee_valid(int32_t dz, int32_t uk, int32_t pk)
{
    if (uk == 0) {
        return 1;
    }
    return (uint8_t)(uk > 0 && uk < PN_PWM_MAX && dz < pk && pk < PN_PWM_MAX);
}

int32_t pn_q_clamp_round(pn_q_t *command, int32_t limit)
{
    pn_q_t high = pn_q_int(limit);
    if (*command > high) {
        *command = high;
    } else if (*command < -high) {
        *command = -high;
    }
    return pn_q_round(*command);
}
