/* hal_avr_twi_slave.c: the actuator board's I2C slave on the ATmega328P's TWI (datasheet section 22.7.3/4).
 *
 * The interrupt handler only moves bytes: a write of the master (to the board's address or the general
 * call) is staged into the receive ring as it arrives and published whole at its STOP, as one record
 * [length | 0x80 for a general call][data]; the main loop takes records out (hal_i2c_slave_take) and
 * handles them. A read of the master gets the answer the main loop published for the last addressed write
 * (hal_i2c_slave_answer_end), or, while there is none yet, the busy answer: one byte 0 (length 0), which
 * the master reads again after PNEUMO_I2C_POLL_US (protocol/i2c.py). Each side only writes its own
 * fields: the handler write_seq (addressed writes published), the main loop answer_len then answer_seq (the
 * write the answer belongs to), so an answer built for an older write is never sent for a newer one.
 *
 * When the ring has no room left for a whole write, the handler stops acknowledging the board's address
 * (TWEA = 0): the master's address is NACKed and it retries (NACK and retry), until the main loop has
 * taken a record and turned acknowledging on again. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "pn_hal_avr.h"

#define TW_ACK ((uint8_t)((1u << TWINT) | (1u << TWEA) | (1u << TWEN) | (1u << TWIE)))
#define TW_NACK ((uint8_t)((1u << TWINT) | (1u << TWEN) | (1u << TWIE)))
#define TW_LISTEN_ON ((uint8_t)((1u << TWEA) | (1u << TWEN) | (1u << TWIE)))
#define RX_GENERAL_CALL 0x80u
#define RX_OVERFLOW 0x40u
#define RECORD_ROOM (1u + PNEUMO_I2C_MAX_TRANSFER)

PN_STATIC_ASSERT(PNEUMO_I2C_MAX_TRANSFER < 0x40u, a_length_leaves_the_record_flags_free);
PN_STATIC_ASSERT(2u * RECORD_ROOM <= PN_RING_BYTES, the_ring_holds_two_writes);

/* TWEA for the next address: acknowledge it only while a whole write fits the ring */
static uint8_t listening(void)
{
    return pn_ring_room(&pn_avr_hal.i2c_in) >= RECORD_ROOM ? TW_ACK : TW_NACK;
}

ISR(TWI_vect)
{
    struct pn_hal *h = &pn_avr_hal;
    uint8_t status = (uint8_t)(TWSR & 0xF8u);
    uint8_t control = TW_ACK;
    switch (status) {
    case 0x60: /* own SLA+W received, ACK returned */
    case 0x68: /* the same after a lost arbitration */
    case 0x70: /* general call received, ACK returned */
    case 0x78:
        h->rx_flags = status >= 0x70u ? RX_GENERAL_CALL : 0u;
        h->rx_len = 0;
        pn_ring_discard(&h->i2c_in);
        (void)pn_ring_stage(&h->i2c_in, 0); /* the record's header, written at the STOP */
        break;
    case 0x80: /* data received (own address), ACK returned */
    case 0x90: /* data received (general call), ACK returned */
        if (h->rx_len < PNEUMO_I2C_MAX_TRANSFER && pn_ring_stage(&h->i2c_in, TWDR)) {
            h->rx_len++;
        } else {
            h->rx_flags |= RX_OVERFLOW;
        }
        control = h->rx_len < PNEUMO_I2C_MAX_TRANSFER ? TW_ACK : TW_NACK; /* NACK a byte beyond a transfer */
        break;
    case 0x88: /* data received, NACK returned: longer than a transfer, dropped; not addressed any more */
    case 0x98:
        pn_ring_discard(&h->i2c_in);
        control = listening();
        break;
    case 0xA0: /* STOP or repeated START while addressed: the write is complete */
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
        control = listening();
        break;
    case 0xA8: /* own SLA+R received, ACK returned: the answer's first byte */
    case 0xB0:
        if (h->answer_seq == h->write_seq && h->answer_len != 0u) {
            h->tx_len = h->answer_len;
            TWDR = h->answer[0];
        } else {
            h->tx_len = 1; /* the busy answer: length 0 */
            TWDR = 0;
        }
        h->tx_at = 1;
        control = h->tx_at < h->tx_len ? TW_ACK : TW_NACK; /* TWEA = 0: the last byte */
        break;
    case 0xB8: /* data transmitted, ACK received: the next byte */
        TWDR = h->tx_at < h->tx_len ? h->answer[h->tx_at] : 0xFFu;
        h->tx_at++;
        control = h->tx_at < h->tx_len ? TW_ACK : TW_NACK;
        break;
    case 0xC0: /* data transmitted, NACK received: the master has what it wanted */
    case 0xC8: /* the last byte transmitted, ACK received */
        control = listening();
        break;
    default: /* 0x00, a bus error: release the lines and start over */
        pn_ring_discard(&h->i2c_in);
        control = (uint8_t)(listening() | (1u << TWSTO));
        break;
    }
    TWCR = control;
}

void pn_avr_i2c_slave_start(uint8_t address)
{
    pn_ring_init(&pn_avr_hal.i2c_in);
    pn_avr_hal.answer[0] = 0;
    TWAR = (uint8_t)((uint8_t)(address << 1) | (1u << TWGCE));
    TWCR = TW_LISTEN_ON;
}

uint8_t hal_i2c_slave_take(pn_hal_t *hal, pn_i2c_write_t *write)
{
    uint8_t header;
    uint8_t i;
    pn_irq_state_t s;
    if (!pn_ring_get(&hal->i2c_in, &header)) {
        return 0;
    }
    write->len = (uint8_t)(header & (uint8_t)~RX_GENERAL_CALL);
    write->general_call = (uint8_t)((header & RX_GENERAL_CALL) != 0u);
    for (i = 0; i < write->len; i++) {
        (void)pn_ring_get(&hal->i2c_in, &write->data[i]); /* published whole: every byte is there */
    }
    if (!write->general_call) {
        hal->taken_seq++;
    }
    /* room for a whole write again: acknowledge the address again if the handler had stopped */
    s = hal_irq_save();
    if (!(TWCR & ((1u << TWEA) | (1u << TWINT))) && pn_ring_room(&hal->i2c_in) >= RECORD_ROOM) {
        TWCR = TW_LISTEN_ON;
    }
    hal_irq_restore(s);
    return 1;
}

uint8_t *hal_i2c_slave_answer_begin(pn_hal_t *hal)
{
    return hal->answer;
}

void hal_i2c_slave_answer_end(pn_hal_t *hal, uint8_t len)
{
    hal->answer_len = len;          /* first the length ... */
    hal->answer_seq = hal->taken_seq; /* ... then the write it answers: the handler sends it from now on */
}
