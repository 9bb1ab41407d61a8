/* pn_board_i2c.c: the actuator board's side of the I2C bus (see pn_board.h and protocol/i2c.py); the same
 * code as the Python firmware's emulator/firmware/i2c_slave.py. */
#include "pn_board.h"

PN_STATIC_ASSERT(PNEUMO_I2C_MAX_PAIRS <= PNEUMO_MAX_WRITE_REGISTERS, pairs_fit_a_write);
PN_STATIC_ASSERT(PNEUMO_I2C_MAX_TRANSFER >= 1 + PNEUMO_MAX_BODY, a_body_fits_a_transfer);

static uint8_t not_answered(uint8_t *rx)
{
    rx[0] = 0;
    return 1;
}

/* FORWARD: the request body is parsed (its CRC checked) and answered; the reply, built as a wire frame at
 * rx + 1, is unframed there into its body. */
static uint8_t forward(pn_board_t *b, const uint8_t *body, uint8_t len, uint8_t *rx)
{
    pn_frame_t frame;
    uint8_t has_header;
    uint8_t wire;
    int16_t body_len;
    if (pn_parse_body(body, len, PN_ACCEPT_REQUESTS, &frame, &has_header) != PN_FRAME_OK) {
        return not_answered(rx);
    }
    wire = pn_board_handle(b, &frame, rx + 1);
    body_len = wire > 1u ? pn_cobs_decode_in_place(rx + 1, (uint8_t)(wire - 1u)) : -1;
    if (body_len < 0) {
        return not_answered(rx);
    }
    rx[0] = (uint8_t)body_len;
    return (uint8_t)(body_len + 1);
}

/* CHECK (apply = 0) or APPLY: count, then count x (register, value u32). */
static uint8_t pairs(pn_board_t *b, const uint8_t *data, uint8_t len, uint8_t apply, uint8_t *rx)
{
    pn_regval_t list[PNEUMO_I2C_MAX_PAIRS];
    uint8_t count;
    uint8_t code;
    uint8_t reg;
    uint8_t i;
    if (len < 1u) {
        return not_answered(rx);
    }
    count = data[0];
    if (count < 1u || count > PNEUMO_I2C_MAX_PAIRS || len != 1u + count * (1u + PNEUMO_WIRE_VALUE_SIZE)) {
        return not_answered(rx);
    }
    for (i = 0; i < count; i++) {
        const uint8_t *at = data + 1 + i * (1u + PNEUMO_WIRE_VALUE_SIZE);
        list[i].reg = at[0];
        list[i].raw = pn_get_u32(at + 1);
    }
    code = apply ? pn_board_write(b, list, count, &reg) : pn_board_check_write(b, list, count, &reg);
    rx[0] = PNEUMO_I2C_WRITE_RESULT_SIZE;
    rx[1] = code;
    rx[2] = code ? reg : PNEUMO_NO_REGISTER;
    return 1u + PNEUMO_I2C_WRITE_RESULT_SIZE;
}

static uint8_t sample(const pn_board_t *b, uint8_t *rx)
{
    pn_sample_t s;
    pn_board_sample(b, &s);
    rx[0] = PNEUMO_BOARD_SAMPLE_SIZE;
    rx[1] = s.board;
    pn_put_u16(rx + 2, (uint16_t)s.position);
    pn_put_u16(rx + 4, (uint16_t)s.force);
    pn_put_u16(rx + 6, (uint16_t)s.pwm);
    pn_put_u16(rx + 8, (uint16_t)s.setpoint);
    rx[10] = s.mode;
    rx[11] = s.status;
    rx[12] = s.faults;
    return 1u + PNEUMO_BOARD_SAMPLE_SIZE;
}

uint8_t pn_board_i2c_transfer(pn_board_t *b, const uint8_t *tx, uint8_t tx_len, uint8_t *rx)
{
    if (tx_len == 0u) {
        return 0; /* the bus scan's probe: acknowledged, nothing more */
    }
    switch (tx[0]) {
    case PNEUMO_I2C_SAMPLE:
        return sample(b, rx);
    case PNEUMO_I2C_FEED:
        pn_board_feed_watchdog(b);
        return 0;
    case PNEUMO_I2C_FORWARD:
        return forward(b, tx + 1, (uint8_t)(tx_len - 1u), rx);
    case PNEUMO_I2C_CHECK:
        return pairs(b, tx + 1, (uint8_t)(tx_len - 1u), 0, rx);
    case PNEUMO_I2C_APPLY:
        return pairs(b, tx + 1, (uint8_t)(tx_len - 1u), 1, rx);
    default:
        return not_answered(rx);
    }
}

uint8_t pn_board_i2c_general_call(pn_board_t *b, const uint8_t *data, uint8_t len)
{
    if (len == 0u) {
        return 0;
    }
    switch (data[0]) {
    case PNEUMO_I2C_TICK:
        return 1;
    case PNEUMO_I2C_LATENESS:
        if (len == PNEUMO_I2C_LATENESS_SIZE) {
            pn_board_set_lateness(b, pn_get_u32(data + 1), pn_get_u32(data + 5), (uint8_t)(data[9] != 0u));
        }
        return 0;
    case PNEUMO_I2C_STOP:
        pn_board_safe_shutdown(b);
        return 0;
    default:
        return 0;
    }
}
