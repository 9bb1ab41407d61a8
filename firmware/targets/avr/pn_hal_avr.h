/* pn_hal_avr.h: the HAL of an ATmega328P board (an Arduino Uno or a bare chip at 16 MHz, 5 V).
 *
 * Pin map (Arduino Uno names; docs/firmware.md, "Flashing an Uno", has the wiring):
 *
 * | pin          | port     | role                                                                     |
 * |--------------|----------|--------------------------------------------------------------------------|
 * | D6 (OC0A)    | PD6      | valve 1 (extend): PWM, Timer0 phase-correct 8-bit, 122.5 Hz              |
 * | D5 (OC0B)    | PD5      | valve 2 (retract): PWM, the same timer                                   |
 * | D2 (INT0)    | PD2      | encoder A: every edge counts (4x quadrature)                             |
 * | D3 (INT1)    | PD3      | encoder B                                                                |
 * | D8           | PB0      | force ADC chip select (active low)                                       |
 * | D11/D12/D13  | PB3-PB5  | SPI MOSI / MISO / SCK to the force ADC                                   |
 * | D10 (SS)     | PB2      | driven low as an output (keeps the SPI a master); unused otherwise       |
 * | A4 / A5      | PC4/PC5  | I2C SDA / SCL (TWI): the bus between the bridge and the boards           |
 * | A0..A3       | PC0-PC3  | actuator: address jumpers, a jumper to GND sets the bit (0x10 + 0..15)   |
 * | D0 / D1      | PD0/PD1  | bridge: UART RX / TX to the host (the Uno's USB serial)                  |
 *
 * Timer1 is the tick timer (CTC, 10 ms, 4 us resolution): it counts the bridge's control periods and gives
 * both images a free-running microsecond clock and a wake-up at least every period, so the main loop feeds
 * the hardware watchdog (120 ms, system reset) even on a silent bus.
 *
 * The force sensor's conditioning feeds a 16-bit bipolar SPI ADC (two's complement, MSB first, one
 * conversion per 16 clocks with chip select low): its code is the 11-bit signed count of eq (40) times 32,
 * so the firmware's n_p is the code's 11 upper bits, the same count the Python firmware reads. (The Uno's
 * own ADC is 10-bit unipolar: on it n_p would be 2 x code - 1024, one bit coarser, and the force loop
 * would no longer see eq (40)'s count.)
 *
 * Valves are safe at reset: every pin is an input (high impedance) until the firmware drives it, so the
 * valve drivers need a pull-down on their input (10 kOhm to GND); the very first start-up code, before
 * .data and .bss are set up, drives the two valve pins low and stops the watchdog a reset left running. */
#ifndef PN_HAL_AVR_H
#define PN_HAL_AVR_H

#include "pn_hal.h"
#include "pneumo_tables.h" /* PN_FW_US_PER_TICK, the identity */

#define PN_AVR_TWI_TWBR 12u /* (16 MHz / 400 kHz - 16) / 2 */

#if defined(PN_AVR_ACTUATOR)
/* The actuator's only ring holds general calls (hal_avr_twi_slave.c): two of the longest, LATENESS. */
#define PN_RING_BYTES 32u
/* The bytes of a general call kept: the longest the board reads (the rest are counted, not kept). */
#define PN_AVR_CALL_KEPT PNEUMO_I2C_LATENESS_SIZE
#endif

#include "pn_ring.h"

/* One image is one role; each links only its own peripherals and keeps only their state. */
struct pn_hal {
    volatile uint8_t pending;     /* an interrupt handed work to the main loop since hal_idle looked */
    volatile uint8_t periods;     /* tick timer periods not yet taken */
    volatile uint16_t period_count; /* every period, wrapping (the microsecond clock's high part) */
#if defined(PN_AVR_ACTUATOR)
    volatile int32_t encoder;     /* counts, moved by the INT0/INT1 handlers */
    pn_ring_t calls;              /* committed general calls: [length | parity][their first bytes] */
    volatile uint8_t slot_state;  /* the addressed write in slot[]: none, received, taken (main loop) */
    volatile uint8_t slot_len;    /* its bytes */
    volatile uint8_t answer_len;  /* bytes of slot[] a read sends ([length][data]; 0: the busy answer) */
    volatile uint8_t parity;      /* flips with every addressed write received (orders the general calls) */
    uint8_t address;              /* the board's own I2C address */
    uint8_t rx_len;               /* handler: bytes of the write being received */
    uint8_t rx_flags;             /* handler: general call, overflow */
    uint8_t tx_at;                /* handler: the next byte of the read being sent */
    uint8_t tx_len;               /* handler: bytes this read sends */
    uint8_t call[PN_AVR_CALL_KEPT]; /* main loop: the general call taken last */
    pn_i2c_write_t taken;         /* main loop: the write taken last (a view of slot[] or call[]) */
    uint8_t slot[PN_HAL_I2C_ANSWER_BYTES]; /* the addressed write at slot + 1, then its answer from slot */
#endif
#if defined(PN_AVR_BRIDGE)
    pn_ring_t uart_in;
    pn_ring_t uart_out;
#endif
};

/* The one HAL instance of the image (the interrupt handlers reach it here). */
extern struct pn_hal pn_avr_hal;

/* Peripherals on, valves closed, interrupts still off (each role's main() enables them). */
void pn_avr_hal_init_common(void);
/* Actuator: encoder, force ADC, valves (closed). */
void pn_avr_hal_init_actuator(void);
/* Actuator: on the bus from now on, at `address` and the general call. */
void pn_avr_i2c_slave_start(uint8_t address);
/* The address the jumpers on A0..A3 select: 0x10 + (bits pulled to GND). */
uint8_t pn_avr_address_jumpers(void);
/* Bridge: the UART at `baud` (8N1) and the I2C master at 400 kHz. */
void pn_avr_hal_init_bridge(uint32_t baud);
/* Wait until `periods` tick-timer periods have passed (asleep), keeping the watchdog fed. */
void pn_avr_wait_periods(uint8_t periods);

#endif /* PN_HAL_AVR_H */
