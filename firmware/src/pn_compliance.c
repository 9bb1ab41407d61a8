/* pn_compliance.c: the compliance law's reference and integrator, eq (41)-(42) with anti-windup
 * (emulator/firmware/compliance.py). */
#include "pn_board_parts.h"

void pn_compliance_reset(pn_compliance_t *c, int32_t error_counts, int16_t adc)
{
    int64_t integral = (int64_t)pn_force_e4(adc) * N7_PER_FORCE_E4 - (int64_t)c->ks * error_counts * N7_PER_KS_COUNT;
    c->integral = (int32_t)(integral > c->i_limit ? c->i_limit : integral < -c->i_limit ? -c->i_limit : integral);
    c->held = 0;
}

/* r_F in 10^-7 N for the position error in counts; updates the integrator (eq 41-42, anti-windup). */
int64_t pn_compliance_reference(pn_compliance_t *c, int32_t error_counts, uint8_t pwm_high, uint8_t pwm_low)
{
    int64_t proportional = (int64_t)c->ks * error_counts * N7_PER_KS_COUNT;
    int64_t candidate = c->integral + (int64_t)c->ki * error_counts * N7_PER_KI_COUNT;
    int64_t unclamped = proportional + candidate;
    int64_t reference;
    uint8_t blocked = 0;
    if (error_counts > 0) {
        blocked = (uint8_t)(pwm_high || unclamped > c->r_limit);
    } else if (error_counts < 0) {
        blocked = (uint8_t)(pwm_low || unclamped < -c->r_limit);
    }
    if (blocked) {
        c->held = 1;
    } else if (candidate > c->i_limit) {
        c->integral = c->i_limit;
        c->held = 1;
    } else if (candidate < -c->i_limit) {
        c->integral = -c->i_limit;
        c->held = 1;
    } else {
        c->integral = (int32_t)candidate; /* within +-i_limit */
        c->held = 0;
    }
    reference = proportional + c->integral;
    if (reference > c->r_limit) {
        return c->r_limit;
    }
    if (reference < -c->r_limit) {
        return -c->r_limit;
    }
    return reference;
}
