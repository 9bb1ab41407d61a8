/* pn_actuator.c: an actuator board's period on top of the HAL (see pn_hal.h); linked where a HAL exists. */
#include "pn_hal.h"

int16_t pn_actuator_period(pn_board_t *board, pn_hal_t *hal)
{
    int16_t duty = fw_tick(board, hal_encoder_read(hal), hal_adc_read(hal));
    hal_pwm_set(hal, duty);
    return duty;
}
