/* hal_avr_bridge.c: the bridge's host UART (interrupt-driven, through two rings) and its I2C master
 * (polled from the main loop, with the bus timing of protocol/i2c.py) on the ATmega328P. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "pn_hal_avr.h"

/* ---- UART: the receive handler puts bytes into uart_in, the send handler takes them from uart_out ---- */

ISR(USART_RX_vect)
{
    uint8_t byte = UDR0;
    (void)pn_ring_put(&pn_avr_hal.uart_in, byte); /* a full ring loses the byte: the decoder resyncs */
    pn_avr_hal.pending = 1;
}

ISR(USART_UDRE_vect)
{
    uint8_t byte;
    if (pn_ring_get(&pn_avr_hal.uart_out, &byte)) {
        UDR0 = byte;
    } else {
        UCSR0B &= (uint8_t)~(1u << UDRIE0); /* nothing left: the handler sleeps until the next write */
    }
}

uint8_t hal_uart_read(pn_hal_t *hal, uint8_t *byte)
{
    return pn_ring_get(&hal->uart_in, byte);
}

uint8_t hal_uart_write(pn_hal_t *hal, const uint8_t *data, uint8_t len)
{
    uint8_t i;
    for (i = 0; i < len; i++) {
        while (!pn_ring_put(&hal->uart_out, data[i])) {
            UCSR0B |= (uint8_t)(1u << UDRIE0); /* full: wait for the handler to send (a frame is whole) */
        }
        UCSR0B |= (uint8_t)(1u << UDRIE0);
    }
    return len;
}

/* ---- I2C master ---------------------------------------------------------------------------------------- */

#define TW_SEND ((uint8_t)((1u << TWINT) | (1u << TWEN)))
#define BYTE_TIMEOUT_US 1000u /* one byte plus a slave's clock stretching, at most */

static uint16_t since(uint16_t start)
{
    return (uint16_t)(hal_time_us(&pn_avr_hal) - start);
}

/* Wait for the TWI to finish what it was told; its status, or 0 on a stuck bus. */
static uint8_t twi_wait(void)
{
    uint16_t start = hal_time_us(&pn_avr_hal);
    while (!(TWCR & (1u << TWINT))) {
        if (since(start) > BYTE_TIMEOUT_US) {
            return 0;
        }
    }
    return (uint8_t)(TWSR & 0xF8u);
}

static void twi_stop(void)
{
    TWCR = (uint8_t)((1u << TWINT) | (1u << TWEN) | (1u << TWSTO));
}

/* START (or repeated START) and the address byte: the status after it (0x18/0x40 acknowledged). */
static uint8_t twi_address(uint8_t sla)
{
    uint8_t status;
    TWCR = (uint8_t)((1u << TWINT) | (1u << TWSTA) | (1u << TWEN));
    status = twi_wait();
    if (status != 0x08u && status != 0x10u) {
        return 0;
    }
    TWDR = sla;
    TWCR = TW_SEND;
    return twi_wait();
}

static uint8_t twi_read(uint8_t ack, uint8_t *byte)
{
    TWCR = (uint8_t)(ack ? (TW_SEND | (1u << TWEA)) : TW_SEND);
    if (twi_wait() != (ack ? 0x50u : 0x58u)) {
        return 0;
    }
    *byte = TWDR;
    return 1;
}

static void wait_us(uint16_t us)
{
    uint16_t start = hal_time_us(&pn_avr_hal);
    while (since(start) < us) {
        wdt_reset();
    }
}

/* The write: the address retried while NACKed, up to the timeout. */
static uint8_t write_phase(uint8_t address, const uint8_t *tx, uint8_t tx_len, uint16_t start)
{
    uint8_t i;
    while (twi_address((uint8_t)(address << 1)) != 0x18u) {
        twi_stop();
        if (since(start) > PNEUMO_I2C_ANSWER_TIMEOUT_US) {
            return PN_I2C_NACK;
        }
        wait_us(PNEUMO_I2C_POLL_US);
    }
    for (i = 0; i < tx_len; i++) {
        TWDR = tx[i];
        TWCR = TW_SEND;
        if (twi_wait() != 0x28u) {
            twi_stop();
            return PN_I2C_TIMEOUT; /* a data byte NACKed: the device dropped the write */
        }
    }
    return PN_I2C_ACK;
}

/* The answer: [length][data], read again while the length is 0 (the device is still working). */
static uint8_t read_phase(uint8_t address, uint8_t *rx, uint8_t rx_len, uint16_t start)
{
    uint8_t length;
    uint8_t i;
    for (;;) {
        uint8_t dummy;
        if (twi_address((uint8_t)((uint8_t)(address << 1) | 1u)) == 0x40u && twi_read(1, &length)) {
            if (length != 0u) {
                break;
            }
            (void)twi_read(0, &dummy); /* the busy answer was the device's last byte */
        }
        twi_stop();
        if (since(start) > PNEUMO_I2C_ANSWER_TIMEOUT_US) {
            rx[0] = 0;
            return PN_I2C_TIMEOUT;
        }
        wait_us(PNEUMO_I2C_POLL_US);
    }
    rx[0] = length;
    for (i = 1; i <= length; i++) {
        uint8_t byte = 0;
        if (!twi_read((uint8_t)(i < length), &byte)) {
            twi_stop();
            rx[0] = 0;
            return PN_I2C_TIMEOUT;
        }
        if (i < rx_len) {
            rx[i] = byte;
        }
    }
    twi_stop();
    return PN_I2C_ACK;
}

uint8_t hal_i2c_transfer(pn_hal_t *hal, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                         uint8_t rx_len)
{
    uint16_t start = hal_time_us(hal);
    uint8_t status = write_phase(address, tx, tx_len, start);
    if (status != PN_I2C_ACK || rx_len == 0u) {
        if (status == PN_I2C_ACK) {
            twi_stop();
        }
        return status;
    }
    return read_phase(address, rx, rx_len, start);
}

/* ---- start-up ---------------------------------------------------------------------------------------- */

void pn_avr_hal_init_bridge(uint32_t baud)
{
    uint16_t ubrr = (uint16_t)((F_CPU / 8u + baud / 2u) / baud - 1u); /* double speed: 115200 is -0.8 % */
    pn_avr_hal_init_common();
    pn_ring_init(&pn_avr_hal.uart_in);
    pn_ring_init(&pn_avr_hal.uart_out);
    UBRR0 = ubrr;
    UCSR0A = (uint8_t)(1u << U2X0);
    UCSR0C = (uint8_t)((1u << UCSZ01) | (1u << UCSZ00)); /* 8N1 */
    UCSR0B = (uint8_t)((1u << RXEN0) | (1u << TXEN0) | (1u << RXCIE0));
    TWSR = 0; /* prescaler 1 */
    TWBR = PN_AVR_TWI_TWBR;
    TWCR = (uint8_t)(1u << TWEN);
}
