/* pn_settings.c: the registers decoded at write time, never per tick (emulator/firmware/settings.py):
 * limits, compensation, compliance bounds, the watchdog; and the gain bank of the mode that runs, decoded
 * by the tick that first needs it (pn_board.h says why). */
#include "pn_board_parts.h"

/* A bank's model maps PWM to its output in mm (position) or N (force); the tick measures in encoder
 * counts (0.01 mm) and in 10^-4 N (eq 40 exactly), so the gains are decoded per count of those units:
 * output gains (b) times 10^unit_decimals, gains on the output (Pc, K_ob) divided by it. The measured
 * values then enter the law as they are read, with no conversion per tick. */
static void pfc_configure(pn_pfc_t *c, const pn_board_t *b, uint8_t base, uint8_t offset_free, uint8_t unit_decimals)
{
    uint8_t i;
    int32_t a_sum = A_ONE;
    int64_t b_sum = 0;
    c->pc = pn_gain_decimal(pn_act_int(b, (uint8_t)(base + PN_BANK_PC)), PN_ACT_DEC_POSITION_PC + unit_decimals);
    for (i = 0; i < 3u; i++) {
        int32_t a = pn_act_int(b, (uint8_t)(base + PN_BANK_A + i));
        int32_t bi = pn_act_int(b, (uint8_t)(base + PN_BANK_C + i));
        c->f[i] = pn_gain_decimal(-a, PN_ACT_DEC_POSITION_A1);
        c->b[i] = pn_gain_decimal(bi, PN_ACT_DEC_POSITION_C1 - unit_decimals);
        c->kc[i] = pn_gain_decimal(pn_act_int(b, (uint8_t)(base + PN_BANK_KC + i)), PN_ACT_DEC_POSITION_KC1);
        c->k[i] = pn_gain_decimal(pn_act_int(b, (uint8_t)(base + PN_BANK_KOB + i)), PN_ACT_DEC_POSITION_KOB1 + unit_decimals);
        c->g[i] = pn_gain_difference(c->kc[i], pn_gain_product(c->pc, c->b[i]));
        a_sum += a;
        b_sum += bi;
    }
    c->a_sum = a_sum;
    c->b_sum = b_sum;
    c->offset_free = offset_free;
}

void pn_decode_settings(pn_board_t *b)
{
    int32_t force_limit;
    b->pwm_limit = (uint8_t)pn_act_raw(b, PN_ACT_I_PWM_LIMIT);
    b->deadzone = (uint8_t)pn_act_raw(b, PN_ACT_I_PWM_DEADZONE);
    b->knee_command = (uint8_t)pn_act_raw(b, PN_ACT_I_POSITION_KNEE_COMMAND);
    b->knee_pwm = (uint8_t)pn_act_raw(b, PN_ACT_I_POSITION_KNEE_PWM);
    b->u_limit = pn_command_limit(b->pwm_limit, b->deadzone, 0, 0);
    b->position_u_limit = pn_command_limit(b->pwm_limit, b->deadzone, b->knee_command, b->knee_pwm);
    b->deadband = (uint16_t)pn_act_raw(b, PN_ACT_I_POSITION_DEADBAND);
    b->force_dither = (uint8_t)(pn_act_raw(b, PN_ACT_I_FORCE_PWM_DITHER) != 0u);
    b->pwm_open_loop = (int16_t)pn_act_int(b, PN_ACT_I_PWM_OPEN_LOOP);
    b->soft_min = (int16_t)pn_act_int(b, PN_ACT_I_SOFT_MIN);
    b->soft_max = (int16_t)pn_act_int(b, PN_ACT_I_SOFT_MAX);
    b->position_setpoint = (int16_t)pn_act_int(b, PN_ACT_I_POSITION_SETPOINT);
    b->force_setpoint = (int16_t)pn_act_int(b, PN_ACT_I_FORCE_SETPOINT);
    b->force_limit = (uint16_t)pn_act_raw(b, PN_ACT_I_FORCE_LIMIT);
    /* compliance: ks, kI raw; |I| and |r_F| bounds in 10^-7 N */
    b->compliance.ks = pn_act_int(b, PN_ACT_I_KS);
    b->compliance.ki = pn_act_int(b, PN_ACT_I_KI);
    b->compliance.i_limit = pn_act_int(b, PN_ACT_I_COMPLIANCE_I_LIMIT) * N7_PER_CENTINEWTON;
    force_limit = b->force_limit ? (int32_t)b->force_limit : PNEUMO_ACT_FORCE_SETPOINT_MAX;
    b->compliance.r_limit = force_limit * N7_PER_CENTINEWTON;
    b->wd_timeout = pn_watchdog_ticks((uint16_t)pn_act_raw(b, PN_ACT_I_WATCHDOG_MS));
}

static uint8_t law_offset_free(const pn_board_t *b)
{
    return (uint8_t)(pn_act_raw(b, PN_ACT_I_CONTROL_LAW) == PNEUMO_LAW_OFFSET_FREE);
}

void pn_banks_changed(pn_board_t *b, uint8_t touched)
{
    if ((touched & b->ctrl_bank) || b->ctrl.offset_free != law_offset_free(b)) {
        b->ctrl_bank = 0;
    }
}

pn_pfc_t *pn_mode_controller(pn_board_t *b, uint8_t mode)
{
    uint8_t bank = mode == POSITION ? 1u : mode == FORCE ? 2u : 4u;
    if (b->ctrl_bank != bank) {
        uint8_t offset_free = law_offset_free(b);
        if (bank == 1u) {
            pfc_configure(&b->ctrl, b, PN_ACT_I_POSITION_A1, offset_free, COUNT_DECIMALS);
        } else {
            pfc_configure(&b->ctrl, b, bank == 2u ? PN_ACT_I_FORCE_A1 : PN_ACT_I_COMPLIANCE_A1, offset_free,
                          PN_FORCE_ADC_DECIMALS);
        }
        b->ctrl_bank = bank;
    }
    return &b->ctrl;
}
