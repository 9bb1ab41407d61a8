/* pn_safety.c: watchdog, force limit, sensor plausibility and stall (emulator/firmware/safety.py). */
#include "pn_board_parts.h"

uint16_t pn_watchdog_ticks(uint16_t ms)
{
    return (uint16_t)((ms + PN_FW_MS_PER_TICK - 1u) / PN_FW_MS_PER_TICK);
}

uint8_t pn_watchdog_tick(pn_board_t *b, uint8_t armed)
{
    if (!armed || b->wd_timeout == 0u) {
        b->wd_count = 0;
        return 0;
    }
    b->wd_count++;
    if (b->wd_count > b->wd_timeout) {
        b->wd_count = 0;
        return 1;
    }
    return 0;
}

/* force in units of 10^-4 N (eq 40, exact) */
int32_t pn_force_e4(int16_t adc)
{
    return (int32_t)(PN_FW_FORCE_E4_OFFSET - PN_FW_FORCE_E4_SLOPE * (int32_t)adc);
}

uint8_t pn_force_limit_exceeded(int16_t adc, uint16_t limit)
{
    int32_t f = pn_force_e4(adc);
    int32_t l = (int32_t)limit * PN_FW_E4_PER_FORCE_UNIT;
    return (uint8_t)(limit > 0u && (f > l || f < -l));
}

uint8_t pn_sensor_fault(int32_t counts, int32_t previous, int16_t adc)
{
    int32_t jump = counts - previous;
    if (adc <= PNEUMO_ACT_FORCE_ADC_MIN || adc >= PNEUMO_ACT_FORCE_ADC_MAX) {
        return 1;
    }
    return (uint8_t)(jump > PN_FW_ENCODER_JUMP_COUNTS || jump < -PN_FW_ENCODER_JUMP_COUNTS);
}

uint8_t pn_stall_update(pn_board_t *b, int32_t counts, int32_t duty)
{
    int32_t mag = duty < 0 ? -duty : duty;
    if (counts != b->stall_last || mag <= b->deadzone) {
        b->stall_count = 0;
    } else if (b->stall_count < PN_FW_STALL_TICKS) {
        b->stall_count++;
    }
    b->stall_last = counts;
    return (uint8_t)(b->stall_count >= PN_FW_STALL_TICKS);
}
