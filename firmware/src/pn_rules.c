/* pn_rules.c: the board's write rules beyond the table's (emulator/firmware/rules.py): soft limits,
 * square wave, knee, faults and the PRBS seed, checked for a whole write before anything is stored. */
#include "pn_board_parts.h"

/* The value of `reg` after the write: the write's own, else the current one. */
static uint32_t value_after(const pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t reg,
                            uint8_t index, uint8_t *written)
{
    uint8_t i;
    for (i = 0; i < n; i++) {
        if (pairs[i].reg == reg) {
            *written = 1;
            return pairs[i].raw;
        }
    }
    *written = 0;
    return pn_act_raw(b, index);
}

uint8_t pn_board_check_write(const pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t *reg)
{
    uint8_t i;
    uint8_t j;
    uint8_t w_min, w_max, w_period, w_high, w_dz, w_uk, w_pk, w_mode, w_clear, w_kind, w_seed, w_bits;
    uint32_t mode, clear;
    for (i = 0; i < n; i++) {
        int16_t index = pn_reg_find(&pn_act_table, pairs[i].reg);
        pn_reg_t entry;
        *reg = pairs[i].reg;
        if (index < 0) {
            return PNEUMO_ERR_UNKNOWN_REGISTER;
        }
        pn_reg_entry(&pn_act_table, (uint8_t)index, &entry);
        if (!(entry.flags & PN_REG_WRITABLE)) {
            return PNEUMO_ERR_READ_ONLY;
        }
        if (!pn_reg_in_range(&entry, pairs[i].raw)) {
            return PNEUMO_ERR_OUT_OF_RANGE;
        }
        for (j = 0; j < i; j++) {
            if (pairs[j].reg == pairs[i].reg) {
                return PNEUMO_ERR_BAD_VALUE;
            }
        }
        if ((entry.flags & PN_REG_IDLE_ONLY) && b->mode != IDLE) {
            return PNEUMO_ERR_WRONG_MODE;
        }
    }
    {
        int32_t soft_min = (int32_t)value_after(b, pairs, n, PN_ACT_SOFT_MIN, PN_ACT_I_SOFT_MIN, &w_min);
        int32_t soft_max = (int32_t)value_after(b, pairs, n, PN_ACT_SOFT_MAX, PN_ACT_I_SOFT_MAX, &w_max);
        if ((w_min || w_max) && soft_min > soft_max) {
            *reg = w_min ? PN_ACT_SOFT_MIN : PN_ACT_SOFT_MAX;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    {
        uint32_t period = value_after(b, pairs, n, PN_ACT_SQUARE_PERIOD, PN_ACT_I_SQUARE_PERIOD, &w_period);
        uint32_t high = value_after(b, pairs, n, PN_ACT_SQUARE_HIGH_TICKS, PN_ACT_I_SQUARE_HIGH_TICKS, &w_high);
        if ((w_period || w_high) && !pn_square_valid(period, high)) {
            *reg = w_high ? PN_ACT_SQUARE_HIGH_TICKS : PN_ACT_SQUARE_PERIOD;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    {
        int32_t dz = (int32_t)value_after(b, pairs, n, PN_ACT_PWM_DEADZONE, PN_ACT_I_PWM_DEADZONE, &w_dz);
        int32_t uk = (int32_t)value_after(b, pairs, n, PN_ACT_POSITION_KNEE_COMMAND,
                                          PN_ACT_I_POSITION_KNEE_COMMAND, &w_uk);
        int32_t pk = (int32_t)value_after(b, pairs, n, PN_ACT_POSITION_KNEE_PWM, PN_ACT_I_POSITION_KNEE_PWM,
                                          &w_pk);
        if ((w_dz || w_uk || w_pk) && !pn_knee_valid(dz, uk, pk)) {
            *reg = w_pk ? PN_ACT_POSITION_KNEE_PWM : w_uk ? PN_ACT_POSITION_KNEE_COMMAND : PN_ACT_PWM_DEADZONE;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    mode = value_after(b, pairs, n, PN_ACT_MODE, PN_ACT_I_MODE, &w_mode);
    if (w_mode && mode != b->mode && mode != IDLE) {
        clear = value_after(b, pairs, n, PN_ACT_CLEAR_FAULTS, PN_ACT_I_CLEAR_FAULTS, &w_clear);
        if (!w_clear) {
            clear = 0;
        }
        if (b->faults & BLOCKING_FAULTS & ~clear) {
            *reg = PN_ACT_MODE;
            return PNEUMO_ERR_FAULT_ACTIVE;
        }
        if (mode == EXCITATION &&
            value_after(b, pairs, n, PN_ACT_EXC_KIND, PN_ACT_I_EXC_KIND, &w_kind) == PNEUMO_EXC_PRBS &&
            !pn_prbs_seed_valid(value_after(b, pairs, n, PN_ACT_PRBS_SEED, PN_ACT_I_PRBS_SEED, &w_seed),
                             value_after(b, pairs, n, PN_ACT_PRBS_BITS, PN_ACT_I_PRBS_BITS, &w_bits))) {
            *reg = PN_ACT_PRBS_SEED;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    *reg = PNEUMO_NO_REGISTER;
    return 0;
}
