/* hal_m0_i2c_slave.c: the actuator board's I2C slave on the STM32G031's I2C1 (RM0444 30.4.10, slave mode),
 * with the same hand-over as the ATmega328P's (targets/avr/hal_avr_twi_slave.c): the handler stages a
 * write into the ring and publishes it whole at its STOP (or the repeated START of a read), a read gets
 * the answer the main loop published for the last addressed write or the busy answer (length 0), and a
 * ring without room for a whole write stops the address from being acknowledged (OA1EN and GCEN off: NACK
 * and retry) until the main loop has taken a record. The peripheral stretches the clock while a flag
 * waits for the handler. */
#include <stddef.h>

#include "pn_hal_m0.h"
#include "stm32g0.h"

#define RX_GENERAL_CALL 0x80u
#define RX_OVERFLOW 0x40u
#define RECORD_ROOM (1u + PNEUMO_I2C_MAX_TRANSFER)
#define ISR_TXE (1u << 0)
#define ISR_TXIS (1u << 1)
#define ISR_RXNE (1u << 2)
#define ISR_ADDR (1u << 3)
#define ISR_NACKF (1u << 4)
#define ISR_STOPF (1u << 5)
#define ISR_ERRORS ((1u << 8) | (1u << 9) | (1u << 10))
#define ISR_DIR (1u << 16)
#define OA1EN (1u << 15)
#define GCEN (1u << 19)
#define RX_OPEN 0x20u

PN_STATIC_ASSERT(2u * RECORD_ROOM <= PN_RING_BYTES, the_ring_holds_two_writes);

static void listen_if_room(struct pn_hal *h)
{
    if (pn_ring_room(&h->i2c_in) >= RECORD_ROOM) {
        I2C_OAR1 |= OA1EN;
        I2C_CR1 |= GCEN;
    } else {
        I2C_OAR1 &= ~OA1EN;
        I2C_CR1 &= ~GCEN;
    }
}

static void end_write(struct pn_hal *h)
{
    if (!(h->rx_flags & RX_OPEN)) {
        return;
    }
    if (h->rx_flags & RX_OVERFLOW) {
        pn_ring_discard(&h->i2c_in);
    } else {
        pn_ring_poke(&h->i2c_in, 0, (uint8_t)(h->rx_len | (h->rx_flags & RX_GENERAL_CALL)));
        pn_ring_commit(&h->i2c_in);
        if (!(h->rx_flags & RX_GENERAL_CALL)) {
            h->write_seq++;
        }
        h->pending = 1;
    }
    h->rx_flags = 0;
    listen_if_room(h);
}

void I2C1_IRQHandler(void);
void I2C1_IRQHandler(void)
{
    struct pn_hal *h = &pn_m0_hal;
    uint32_t isr = I2C_ISR;
    if (isr & ISR_ADDR) {
        end_write(h); /* a repeated START ends the write before it */
        if (isr & ISR_DIR) {
            h->reading = 1;
            h->tx_at = 0;
            h->tx_len = (h->answer_seq == h->write_seq && h->answer_len != 0u) ? h->answer_len : 0u;
            I2C_ISR = ISR_TXE; /* flush what an earlier read left in TXDR */
        } else {
            h->reading = 0;
            h->rx_len = 0;
            h->rx_flags = (uint8_t)(RX_OPEN | (((isr >> 17) & 0x7Fu) == 0u ? RX_GENERAL_CALL : 0u));
            pn_ring_discard(&h->i2c_in);
            (void)pn_ring_stage(&h->i2c_in, 0); /* the record's header, written at the end */
        }
        I2C_ICR = ISR_ADDR;
    }
    if (isr & ISR_RXNE) {
        uint8_t byte = (uint8_t)I2C_RXDR;
        if (h->rx_len < PNEUMO_I2C_MAX_TRANSFER && pn_ring_stage(&h->i2c_in, byte)) {
            h->rx_len++;
        } else {
            h->rx_flags |= RX_OVERFLOW;
        }
    }
    if (isr & ISR_TXIS) {
        uint8_t byte = 0xFFu;
        if (h->tx_len == 0u) {
            byte = h->tx_at == 0u ? 0u : 0xFFu; /* the busy answer: length 0 */
        } else if (h->tx_at < h->tx_len) {
            byte = h->answer[h->tx_at];
        }
        h->tx_at++;
        I2C_TXDR = byte;
    }
    if (isr & ISR_NACKF) {
        I2C_ICR = ISR_NACKF; /* the master NACKed its last byte */
    }
    if (isr & ISR_STOPF) {
        end_write(h);
        h->reading = 0;
        I2C_ICR = ISR_STOPF;
    }
    if (isr & ISR_ERRORS) {
        pn_ring_discard(&h->i2c_in);
        h->rx_flags = 0;
        I2C_ICR = ISR_ERRORS;
    }
}

void pn_m0_i2c_slave_start(uint8_t address)
{
    pn_ring_init(&pn_m0_hal.i2c_in);
    pn_m0_hal.answer[0] = 0;
    pn_m0_hal.address = address;
    /* PB6 SCL, PB7 SDA: alternate function 6, open drain */
    GPIO_MODER(GPIOB_BASE) = (GPIO_MODER(GPIOB_BASE) & ~(0xFu << 12)) | (0xAu << 12);
    REG32(GPIOB_BASE + 0x04u) |= (1u << 6) | (1u << 7);
    GPIO_AFRL(GPIOB_BASE) = (GPIO_AFRL(GPIOB_BASE) & ~(0xFFu << 24)) | (0x66u << 24);
    I2C_CR1 = 0;
    I2C_TIMINGR = I2C_TIMING_400KHZ_16MHZ;
    I2C_OAR1 = OA1EN | ((uint32_t)address << 1);
    I2C_CR1 = GCEN | (1u << 7) | (1u << 5) | (1u << 4) | (1u << 3) | (1u << 2) | (1u << 1) | (1u << 0);
    NVIC_ISER = 1u << IRQ_I2C1;
}

const pn_i2c_write_t *hal_i2c_slave_take(pn_hal_t *hal)
{
    pn_i2c_write_t *write = &hal->taken;
    uint8_t header;
    uint8_t i;
    pn_irq_state_t s;
    if (!pn_ring_get(&hal->i2c_in, &header)) {
        return NULL;
    }
    write->len = (uint8_t)(header & (uint8_t)~RX_GENERAL_CALL);
    write->general_call = (uint8_t)((header & RX_GENERAL_CALL) != 0u);
    write->data = hal->taken_data;
    for (i = 0; i < write->len; i++) {
        (void)pn_ring_get(&hal->i2c_in, &hal->taken_data[i]);
    }
    if (!write->general_call) {
        hal->taken_seq++;
    }
    s = hal_irq_save();
    if (!(hal->rx_flags & RX_OPEN)) {
        listen_if_room(hal);
    }
    hal_irq_restore(s);
    return write;
}

uint8_t *hal_i2c_slave_answer_begin(pn_hal_t *hal)
{
    return hal->answer;
}

void hal_i2c_slave_answer_end(pn_hal_t *hal, uint8_t len)
{
    hal->answer_len = len;
    __asm__ volatile("" ::: "memory"); /* the length is stored before the write it belongs to is named */
    hal->answer_seq = hal->taken_seq;
}
