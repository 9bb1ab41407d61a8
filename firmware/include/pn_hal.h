/* pn_hal.h: the hardware a board touches, as a handful of functions each target implements once.
 *
 * Every function takes the target's own context (struct pn_hal, defined by the target: register
 * addresses, ring buffers, a simulated plant on the host), so the portable code holds no globals and a
 * host test can run several boards side by side. firmware/host/pn_hal_host.c is the host implementation;
 * docs/firmware.md sketches the PSoC one. */
#ifndef PN_HAL_H
#define PN_HAL_H

#include "pn_board.h"

typedef struct pn_hal pn_hal_t;

/* Signed duty -255..255 to the two valves: + pulses valve 1 (extend), - valve 2 (retract). */
void hal_pwm_set(pn_hal_t *hal, int16_t duty);
/* Encoder position in counts (0.01 mm). */
int32_t hal_encoder_read(pn_hal_t *hal);
/* Force ADC count n_p (11-bit signed, eq 40). */
int16_t hal_adc_read(pn_hal_t *hal);
/* One received UART byte into *byte: 1 if one was waiting, else 0. */
uint8_t hal_uart_read(pn_hal_t *hal, uint8_t *byte);
/* Queue bytes for the UART; returns how many were taken (the rest is the caller's to retry). */
uint8_t hal_uart_write(pn_hal_t *hal, const uint8_t *data, uint8_t len);
/* I2C master: write tx_len bytes to `address`, then read rx_len bytes; 0 acknowledged, 1 NACK, 2 timeout. */
uint8_t hal_i2c_transfer(pn_hal_t *hal, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                         uint8_t rx_len);

/* One control period of an actuator board: sensors in, fw_tick, duty out. Returns the duty. */
int16_t pn_actuator_period(pn_board_t *board, pn_hal_t *hal);

#endif /* PN_HAL_H */
