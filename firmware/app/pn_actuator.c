/* pn_actuator.c: an actuator board's main loop on its HAL (see pn_actuator.h); linked where a HAL exists. */
#include "pn_actuator.h"

PN_STATIC_ASSERT(PN_HAL_I2C_ANSWER_BYTES == PN_I2C_ANSWER_BUFFER, hal_answer_buffer_holds_an_answer);

int16_t pn_actuator_period(pn_board_t *board, pn_hal_t *hal)
{
    int16_t duty = fw_tick(board, hal_encoder_read(hal), hal_adc_read(hal));
    hal_pwm_set(hal, duty);
    return duty;
}

void pn_actuator_start(pn_actuator_t *a, pn_hal_t *hal, uint8_t address, const pn_board_identity_t *identity)
{
    pn_board_init(&a->board, address, identity);
    pn_board_observe(&a->board, hal_encoder_read(hal), hal_adc_read(hal));
}

void pn_actuator_service(pn_actuator_t *a, pn_hal_t *hal)
{
    pn_i2c_write_t *w = &a->write;
    while (hal_i2c_slave_take(hal, w)) {
        if (w->general_call) {
            if (pn_board_i2c_general_call(&a->board, w->data, w->len)) {
                (void)pn_actuator_period(&a->board, hal);
            }
        } else {
            uint8_t *answer = hal_i2c_slave_answer_begin(hal);
            hal_i2c_slave_answer_end(hal, pn_board_i2c_transfer(&a->board, w->data, w->len, answer));
        }
    }
}
