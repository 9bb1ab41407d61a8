/* pn_actuator.c: an actuator board's main loop on its HAL (see pn_actuator.h); linked where a HAL exists. */
#include "pn_actuator.h"

PN_STATIC_ASSERT(PN_HAL_I2C_ANSWER_BYTES == PN_I2C_ANSWER_BUFFER, hal_answer_buffer_holds_an_answer);

int16_t pn_actuator_period(pn_board_t *board, pn_hal_t *hal)
{
    int16_t duty = fw_tick(board, hal_encoder_read(hal), hal_adc_read(hal));
    hal_pwm_set(hal, duty);
    return duty;
}

uint8_t pn_actuator_identity(pn_hal_t *hal, uint8_t fallback_address, pn_board_identity_t *identity)
{
    uint8_t block[PN_IDENTITY_BYTES];
    uint16_t sum = 0;
    uint16_t check;
    uint8_t i;
    identity->firmware_major = PN_FW_FIRMWARE_MAJOR;
    identity->firmware_minor = PN_FW_FIRMWARE_MINOR;
    identity->firmware_patch = PN_FW_FIRMWARE_PATCH;
    identity->board_id = fallback_address;
    identity->capabilities = (uint16_t)(PN_FW_BOARD_CAPABILITIES & ~PNEUMO_CAP_SIMULATED);
    if (hal_nv_read(hal, (uint16_t)(hal_nv_size(hal) - PN_IDENTITY_BYTES), block, PN_IDENTITY_BYTES) != PN_NV_OK) {
        return fallback_address;
    }
    for (i = 0; i < PN_IDENTITY_BYTES - 2u; i++) {
        sum = (uint16_t)(sum + block[i]);
    }
    check = (uint16_t)(block[8] | (uint16_t)block[9] << 8);
    sum = (uint16_t)~sum;
    if (sum != check || block[6] < PNEUMO_ACTUATOR_ADDRESS_MIN || block[6] > PNEUMO_ACTUATOR_ADDRESS_MAX) {
        return fallback_address; /* erased, or never written */
    }
    identity->board_id = (uint32_t)block[0] | (uint32_t)block[1] << 8 | (uint32_t)block[2] << 16 |
                         (uint32_t)block[3] << 24;
    identity->capabilities = (uint16_t)(block[4] | (uint16_t)block[5] << 8);
    return block[6];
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
