/* pn_hal_m0.h: the HAL of a Cortex-M0+ board, an STM32G031 (NUCLEO-G031K8: 64 KB flash, 8 KB SRAM) on its
 * 16 MHz internal oscillator, the reset clock (registers: RM0444, the STM32G0x1 reference manual).
 *
 * Pin map (the same sensor and valve wiring as the ATmega328P board, pn_hal_avr.h):
 *
 * | pin       | function            | role                                                                 |
 * |-----------|---------------------|----------------------------------------------------------------------|
 * | PA6       | TIM3_CH1 (AF1)      | valve 1 (extend): PWM 0..255, 122.5 Hz                               |
 * | PA7       | TIM3_CH2 (AF1)      | valve 2 (retract)                                                    |
 * | PA0 / PA1 | TIM2_CH1/CH2 (AF2)  | encoder A / B: TIM2 in encoder mode 3 counts every edge in hardware  |
 * | PB3/4/5   | SPI1 SCK/MISO/MOSI  | the force ADC (16-bit bipolar, n_p x 32), chip select PB0            |
 * | PB6 / PB7 | I2C1 SCL/SDA (AF6)  | the bus between the bridge and the boards                            |
 * | PA2 / PA3 | USART2 TX/RX (AF1)  | bridge: the host link (the Nucleo's ST-LINK virtual COM port)        |
 * | PA8..PA11 | inputs, pull-up     | actuator: address jumpers (a jumper to GND sets the bit, 0x10 + 0..15)|
 *
 * SysTick is the tick timer (10 ms) and the microsecond clock; the independent watchdog (120 ms) resets a
 * hung loop. The last flash page (2 KB at 0x0800F800, outside the image, link.ld) is the non-volatile
 * store; its first NV_BYTES are the block hal_nv_read/hal_nv_write see (a write erases and reprograms the
 * page: about 25 ms, with the core stalled). The encoder needs no interrupt at all: TIM2 is a 32-bit
 * quadrature counter. Every pin is an input at reset, so the valve drivers need a pull-down (as on the
 * AVR) until the PWM drives them. */
#ifndef PN_HAL_M0_H
#define PN_HAL_M0_H

#include "pn_hal.h"
#include "pn_ring.h"
#include "pneumo_tables.h"

#define PN_M0_NV_BYTES 1024u

struct pn_hal {
    volatile uint8_t pending;       /* an interrupt handed work to the main loop since hal_idle looked */
    volatile uint8_t periods;       /* tick timer periods not yet taken */
    volatile uint16_t period_count; /* every period, wrapping */
#if defined(PN_M0_ACTUATOR)
    pn_ring_t i2c_in;               /* committed writes: [length | 0x80 for a general call][data] */
    volatile uint8_t write_seq;
    volatile uint8_t answer_seq;
    volatile uint8_t answer_len;
    uint8_t taken_seq;
    uint8_t rx_len;
    uint8_t rx_flags;
    uint8_t tx_at;
    uint8_t tx_len;
    uint8_t reading;                /* handler: the master is reading */
    uint8_t answer[PN_HAL_I2C_ANSWER_BYTES];
    pn_i2c_write_t taken;           /* main loop: the write taken last, a view of taken_data */
    uint8_t taken_data[PNEUMO_I2C_MAX_TRANSFER];
    uint8_t address;
#endif
#if defined(PN_M0_BRIDGE)
    pn_ring_t uart_in;
    pn_ring_t uart_out;
#endif
};

extern struct pn_hal pn_m0_hal;

/* SysTick, the watchdog and the clocks of the GPIO ports. */
void pn_m0_hal_init_common(void);
/* Actuator: valves (closed), encoder, force ADC. */
void pn_m0_hal_init_actuator(void);
/* Actuator: on the bus from now on, at `address` and the general call. */
void pn_m0_i2c_slave_start(uint8_t address);
/* The address the jumpers on PA8..PA11 select: 0x10 + (bits pulled to GND). */
uint8_t pn_m0_address_jumpers(void);
/* Bridge: USART2 at `baud` (8N1) and I2C1 as the 400 kHz master. */
void pn_m0_hal_init_bridge(uint32_t baud);
/* Wait until `periods` tick-timer periods have passed (asleep), keeping the watchdog fed. */
void pn_m0_wait_periods(uint8_t periods);

#endif /* PN_HAL_M0_H */
