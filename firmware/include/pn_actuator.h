/* pn_actuator.h: an actuator board's main loop on its HAL (app/pn_actuator.c).
 *
 * The target's main() initialises its HAL, then calls pn_actuator_start once and, for ever,
 * pn_actuator_service and hal_idle. The I2C slave's interrupt handler only collects the master's writes
 * (into a ring, pn_ring.h, or, on the ATmega328P, the one addressed write in flight into the buffer its
 * answer is built in); pn_actuator_service takes them in arrival order and answers each one
 * (pn_board_i2c_transfer builds the answer in the HAL's answer buffer) or, for a general call, runs the
 * control period when it is the TICK. A request is therefore handled whole in the main loop, never while
 * another one is half received, and an answer is read by the master only once it is complete (until then
 * it reads the busy answer, length 0, and asks again). The board's persistent registers are loaded from
 * the start of the HAL's non-volatile store at start-up and on RESTORE; a SAVE or ERASE writes it one
 * changed byte per control period (pn_nvstore.h), and NV_SAVES counts up when the last byte is written. */
#ifndef PN_ACTUATOR_H
#define PN_ACTUATOR_H

#include "pn_board.h"
#include "pn_hal.h"
#include "pn_nvstore.h"

/* An actuator board and a SAVE or ERASE of the non-volatile store in progress (in the target's static RAM;
 * the transaction the main loop handles stays in the HAL's buffer). */
typedef struct {
    pn_board_t board;
    pn_nv_writer_t nv;
    uint32_t nv_tick; /* the board's tick of the last byte written */
    uint8_t nv_busy;  /* PNEUMO_NV_SAVE or PNEUMO_NV_ERASE in progress, else 0 */
    uint8_t nv_valid; /* the memory holds a valid image (checked at power-up, or written since) */
} pn_actuator_t;

/* The identity block at the end of the non-volatile store: production data written once per board
 * (BOARD_ID, CAPABILITIES, the I2C address; little-endian, and the complement of the bytes' sum). */
#define PN_IDENTITY_BYTES 10u

/* The board's identity and address: the block's when it is valid, else BOARD_ID = `fallback_address`, the
 * image's capabilities without SIMULATED, and `fallback_address` (the target's address jumpers). */
uint8_t pn_actuator_identity(pn_hal_t *hal, uint8_t fallback_address, pn_board_identity_t *identity);
/* The board at `address` with its defaults, its sensors read once (the live registers show them). */
void pn_actuator_start(pn_actuator_t *a, pn_hal_t *hal, uint8_t address, const pn_board_identity_t *identity);
/* Handle every transaction waiting, in arrival order. */
void pn_actuator_service(pn_actuator_t *a, pn_hal_t *hal);
/* One control period: sensors in, fw_tick, duty out. Returns the duty. */
int16_t pn_actuator_period(pn_board_t *board, pn_hal_t *hal);

#endif /* PN_ACTUATOR_H */
