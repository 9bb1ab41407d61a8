/* pn_hal.h: the hardware a board touches, as a small set of functions each target implements once.
 *
 * The portable core (src/) and what runs on it (app/) call these; each target implements them in its own
 * folder, firmware/targets/<target>/, beside its main loop and its interrupt handlers, as Klipper keeps
 * src/avr and src/stm32. The HAL sits below the core: this header knows no board, no bridge, no codec.
 *
 * Every function takes the target's own context (struct pn_hal, defined by the target: ring buffers, pin
 * state, a simulated plant on the host), so the portable code holds no globals and a host test can run
 * several boards side by side. Interrupt handlers only move bytes into ring buffers (pn_ring.h); frames and
 * transactions are handled in the main loop, which takes them out through the functions below. */
#ifndef PN_HAL_H
#define PN_HAL_H

#include "pn_port.h"
#include "pneumo_protocol.h"

typedef struct pn_hal pn_hal_t;

/* ---- critical sections ------------------------------------------------------------------------------- */

/* The interrupt enable state: hal_irq_save turns interrupts off and returns what it was, hal_irq_restore
 * puts it back, so sections nest. Used around any multi-byte value an interrupt handler changes (the
 * encoder count, a ring's published index pair). */
typedef uint8_t pn_irq_state_t;
pn_irq_state_t hal_irq_save(void);
void hal_irq_restore(pn_irq_state_t state);

/* ---- time, idle, watchdog ---------------------------------------------------------------------------- */

/* Control periods (PN_FW_US_PER_TICK each) the tick timer counted since the last call (at most 255): the
 * bridge runs one device tick per period. The actuator boards are clocked by the bridge's TICK call. */
uint8_t hal_tick_take(pn_hal_t *hal);
/* Microseconds of a free-running clock (wraps): the I2C master's poll and answer timeouts. */
uint16_t hal_time_us(pn_hal_t *hal);
/* The main loop has nothing to do: wait for an interrupt, unless input already waits (no lost wake-up). */
void hal_idle(pn_hal_t *hal);
/* The main loop is alive: the hardware watchdog starts over (a hung loop resets the MCU, valves closed). */
void hal_watchdog_feed(pn_hal_t *hal);

/* ---- valves and sensors ------------------------------------------------------------------------------ */

/* Signed duty -255..255 to the two valves: + pulses valve 1 (extend), - valve 2 (retract). */
void hal_pwm_set(pn_hal_t *hal, int16_t duty);
/* Encoder position in counts (0.01 mm). */
int32_t hal_encoder_read(pn_hal_t *hal);
/* Force ADC count n_p (11-bit signed, eq 40). */
int16_t hal_adc_read(pn_hal_t *hal);

/* ---- UART (the bridge's host link) ------------------------------------------------------------------- */

/* One received byte into *byte: 1 if one was waiting, else 0. */
uint8_t hal_uart_read(pn_hal_t *hal, uint8_t *byte);
/* Queue bytes for sending; returns how many were taken (the rest is the caller's to retry or drop). */
uint8_t hal_uart_write(pn_hal_t *hal, const uint8_t *data, uint8_t len);

/* ---- I2C master (the bridge) ------------------------------------------------------------------------- */

#define PN_I2C_ACK 0u     /* acknowledged (and, with an answer, the answer came within the timeout) */
#define PN_I2C_NACK 1u    /* nobody acknowledged the address for PNEUMO_I2C_ANSWER_TIMEOUT_US */
#define PN_I2C_TIMEOUT 2u /* the device acknowledged but its answer stayed empty (length 0) until the timeout */

/* Write tx_len bytes to `address` (0x00: a general call), then, when rx_len > 0, read the answer
 * [length][length bytes] into rx (at most rx_len bytes): a device still working answers length 0 and is
 * read again every PNEUMO_I2C_POLL_US until PNEUMO_I2C_ANSWER_TIMEOUT_US (protocol/i2c.py). */
uint8_t hal_i2c_transfer(pn_hal_t *hal, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                         uint8_t rx_len);

/* ---- I2C slave (an actuator board) ------------------------------------------------------------------- */

/* Room an answer is built in: the length byte, and a reply built as a wire frame before it is unframed. */
#define PN_HAL_I2C_ANSWER_BYTES (1 + PNEUMO_MAX_WIRE_FRAME)

/* One complete write of the master (address, data, stop) as the slave's interrupt handler received it: a
 * view of bytes the HAL keeps. */
typedef struct {
    uint8_t len;
    uint8_t general_call; /* sent to address 0x00 */
    const uint8_t *data;
} pn_i2c_write_t;

/* The oldest write not yet taken, in arrival order, or NULL. An addressed write's bytes stay valid until
 * hal_i2c_slave_answer_end, a general call's until the next take. */
const pn_i2c_write_t *hal_i2c_slave_take(pn_hal_t *hal);
/* The buffer the answer to the write taken last is built in (PN_HAL_I2C_ANSWER_BYTES bytes); until
 * hal_i2c_slave_answer_end, a read of the master gets the busy answer (length 0) or is not acknowledged.
 * It may hold the write itself, one byte on (the ATmega328P keeps one buffer for both):
 * pn_board_i2c_transfer reads a write whole before it writes the answer. */
uint8_t *hal_i2c_slave_answer_begin(pn_hal_t *hal);
/* The answer is `len` bytes ([length][data]; 0: none): the master's next read gets it, unless another
 * addressed write arrived meanwhile (the answer belongs to the write it was built for). */
void hal_i2c_slave_answer_end(pn_hal_t *hal, uint8_t len);

/* ---- non-volatile store (EEPROM, flash page, or memory on the host) ---------------------------------- */

#define PN_NV_OK 0u
#define PN_NV_RANGE 1u /* offset + len beyond hal_nv_size */
#define PN_NV_FAILED 2u /* the memory refused the write (worn out, locked); the block may be half written */

/* Bytes the store holds. */
uint16_t hal_nv_size(pn_hal_t *hal);
/* Read len bytes at offset: PN_NV_OK or PN_NV_RANGE. Erased memory reads 0xFF. */
uint8_t hal_nv_read(pn_hal_t *hal, uint16_t offset, uint8_t *data, uint16_t len);
/* Write len bytes at offset (only the bytes that change are programmed): PN_NV_OK, PN_NV_RANGE or
 * PN_NV_FAILED. Blocks until written (an EEPROM byte takes about 3.4 ms: call it while idle, never from an
 * interrupt handler). */
uint8_t hal_nv_write(pn_hal_t *hal, uint16_t offset, const uint8_t *data, uint16_t len);

#endif /* PN_HAL_H */
