/* hal_avr_twi_slave.c: the actuator board's I2C slave on the ATmega328P's TWI (datasheet section 22.7.3/4).
 *
 * The interrupt handler only moves bytes. One addressed write is in flight at a time: the bridge sends a
 * board its next request once it has the answer to the one before (or has given up on it), so the write
 * is received straight into the buffer its answer is then built in (slot: the write at slot + 1, the
 * answer [length][data] from slot + 0; pn_board_i2c_transfer reads the write whole before it writes the
 * answer). From the write's STOP until the main loop has answered it, TWAR holds the general call alone:
 * the board's own address is not acknowledged, and the master's reads and next write are retried (NACK
 * and retry, every PNEUMO_I2C_POLL_US: protocol/i2c.py). A read while the slot is free gets the answer to
 * the last write, or the busy answer (one byte 0, length 0) when it had none.
 *
 * General calls (TICK, LATENESS, STOP) go to every board at once, so a busy board still takes them: each
 * is staged into a small ring as it arrives and published whole at its STOP, as one record [length |
 * parity][its first PN_AVR_CALL_KEPT bytes] (no general call reads further). The parity is the addressed
 * writes' count, modulo 2, when the call arrived: a call that came after the write waiting in the slot has
 * that write's parity and is taken after it; every other call waiting came before it (the slot holds one
 * write, and the next is refused until it is answered). When the ring has no room for one more call, the
 * handler stops acknowledging altogether (TWEA = 0) until the main loop has taken one. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stddef.h>

#include "pn_hal_avr.h"

#define TW_ACK ((uint8_t)((1u << TWINT) | (1u << TWEA) | (1u << TWEN) | (1u << TWIE)))
#define TW_NACK ((uint8_t)((1u << TWINT) | (1u << TWEN) | (1u << TWIE)))
#define TW_LISTEN_ON ((uint8_t)((1u << TWEA) | (1u << TWEN) | (1u << TWIE)))
#define RX_GENERAL_CALL 0x80u
#define RX_OVERFLOW 0x40u
#define CALL_PARITY 0x40u
#define CALL_LENGTH 0x3Fu
#define CALL_ROOM (1u + PN_AVR_CALL_KEPT)
#define SLOT_FREE 0u
#define SLOT_RECEIVED 1u
#define SLOT_TAKEN 2u

PN_STATIC_ASSERT(PNEUMO_I2C_MAX_TRANSFER <= CALL_LENGTH, a_length_leaves_the_parity_bit_free);
PN_STATIC_ASSERT(2u * CALL_ROOM <= PN_RING_BYTES - 1u, the_ring_holds_two_general_calls);
PN_STATIC_ASSERT(1u + PNEUMO_I2C_MAX_TRANSFER <= PN_HAL_I2C_ANSWER_BYTES, the_slot_holds_a_write);

/* TWEA for the next address: acknowledge only while one more general call fits the ring */
static uint8_t listening(void)
{
    return pn_ring_room(&pn_avr_hal.calls) >= CALL_ROOM ? TW_ACK : TW_NACK;
}

/* TWAR: the board's own address while the slot is free, else the general call alone */
static void own_address(uint8_t on)
{
    TWAR = (uint8_t)((on ? (uint8_t)(pn_avr_hal.address << 1) : 0u) | (1u << TWGCE));
}

/* a byte of the write being received: into the slot, or, of a general call, the ring (only the first
 * PN_AVR_CALL_KEPT bytes are kept); TWCR's answer to it */
static uint8_t receive(struct pn_hal *h, uint8_t byte)
{
    if (h->rx_len >= PNEUMO_I2C_MAX_TRANSFER) {
        return TW_NACK; /* cannot happen: the byte before was NACKed */
    }
    if (h->rx_flags & RX_GENERAL_CALL) {
        if (h->rx_len < PN_AVR_CALL_KEPT && !pn_ring_stage(&h->calls, byte)) {
            h->rx_flags |= RX_OVERFLOW;
        }
    } else {
        h->slot[1u + h->rx_len] = byte;
    }
    h->rx_len++;
    return h->rx_len < PNEUMO_I2C_MAX_TRANSFER ? TW_ACK : TW_NACK; /* NACK a byte beyond a transfer */
}

/* STOP or repeated START while addressed: the write is complete */
static void commit(struct pn_hal *h)
{
    if (h->rx_flags & RX_OVERFLOW) {
        pn_ring_discard(&h->calls);
    } else if (h->rx_flags & RX_GENERAL_CALL) {
        pn_ring_poke(&h->calls, 0, (uint8_t)(h->rx_len | h->parity));
        pn_ring_commit(&h->calls);
        h->pending = 1;
    } else {
        h->slot_len = h->rx_len;
        h->slot_state = SLOT_RECEIVED;
        h->parity ^= CALL_PARITY;
        own_address(0);
        h->pending = 1;
    }
}

ISR(TWI_vect)
{
    struct pn_hal *h = &pn_avr_hal;
    uint8_t status = (uint8_t)(TWSR & 0xF8u);
    uint8_t control = TW_ACK;
    switch (status) {
    case 0x60: /* own SLA+W received, ACK returned (only while the slot is free) */
    case 0x68: /* the same after a lost arbitration */
    case 0x70: /* general call received, ACK returned */
    case 0x78:
        h->rx_flags = status >= 0x70u ? RX_GENERAL_CALL : 0u;
        h->rx_len = 0;
        pn_ring_discard(&h->calls);
        if (h->rx_flags) {
            (void)pn_ring_stage(&h->calls, 0); /* the record's header, written at the STOP */
        } else {
            h->answer_len = 0; /* the last answer belonged to the write before */
        }
        break;
    case 0x80: /* data received (own address), ACK returned */
    case 0x90: /* data received (general call), ACK returned */
        control = receive(h, TWDR);
        break;
    case 0x88: /* data received, NACK returned: longer than a transfer, dropped; not addressed any more */
    case 0x98:
        pn_ring_discard(&h->calls);
        control = listening();
        break;
    case 0xA0: /* STOP or repeated START while addressed */
        commit(h);
        control = listening();
        break;
    case 0xA8: /* own SLA+R received, ACK returned: the answer's first byte */
    case 0xB0:
        h->tx_len = h->answer_len != 0u ? h->answer_len : 1u; /* else the busy answer: length 0 */
        TWDR = h->answer_len != 0u ? h->slot[0] : 0u;
        h->tx_at = 1;
        control = h->tx_at < h->tx_len ? TW_ACK : TW_NACK; /* TWEA = 0: the last byte */
        break;
    case 0xB8: /* data transmitted, ACK received: the next byte */
        TWDR = h->tx_at < h->tx_len ? h->slot[h->tx_at] : 0xFFu;
        h->tx_at++;
        control = h->tx_at < h->tx_len ? TW_ACK : TW_NACK;
        break;
    case 0xC0: /* data transmitted, NACK received: the master has what it wanted */
    case 0xC8: /* the last byte transmitted, ACK received */
        control = listening();
        break;
    default: /* 0x00, a bus error: release the lines and start over */
        pn_ring_discard(&h->calls);
        control = (uint8_t)(listening() | (1u << TWSTO));
        break;
    }
    TWCR = control;
}

void pn_avr_i2c_slave_start(uint8_t address)
{
    pn_ring_init(&pn_avr_hal.calls);
    pn_avr_hal.address = address;
    pn_avr_hal.slot_state = SLOT_FREE;
    pn_avr_hal.answer_len = 0;
    own_address(1);
    TWCR = TW_LISTEN_ON;
}

/* The oldest general call waiting into call[] (a critical section: the handler may stage the next) */
static const pn_i2c_write_t *take_call(pn_hal_t *hal, uint8_t header)
{
    uint8_t kept;
    uint8_t i;
    pn_irq_state_t s;
    hal->taken.len = (uint8_t)(header & CALL_LENGTH);
    hal->taken.general_call = 1;
    hal->taken.data = hal->call;
    kept = hal->taken.len < PN_AVR_CALL_KEPT ? hal->taken.len : (uint8_t)PN_AVR_CALL_KEPT;
    (void)pn_ring_get(&hal->calls, &header);
    for (i = 0; i < kept; i++) {
        (void)pn_ring_get(&hal->calls, &hal->call[i]); /* published whole: every byte is there */
    }
    /* room for a call again: acknowledge again if the handler had stopped */
    s = hal_irq_save();
    if (!(TWCR & ((1u << TWEA) | (1u << TWINT))) && pn_ring_room(&hal->calls) >= CALL_ROOM) {
        TWCR = TW_LISTEN_ON;
    }
    hal_irq_restore(s);
    return &hal->taken;
}

const pn_i2c_write_t *hal_i2c_slave_take(pn_hal_t *hal)
{
    uint8_t received = (uint8_t)(hal->slot_state == SLOT_RECEIVED); /* first: then the calls it came after */
    uint8_t header = 0;
    uint8_t call = pn_ring_used(&hal->calls) != 0u;
    if (call) {
        header = hal->calls.buf[hal->calls.tail];
    }
    __asm__ volatile("" ::: "memory"); /* the slot's bytes are read after its state */
    if (received && (!call || (header & CALL_PARITY) == hal->parity)) {
        hal->slot_state = SLOT_TAKEN; /* the call came after the write: the write first */
        hal->taken.len = hal->slot_len;
        hal->taken.general_call = 0;
        hal->taken.data = hal->slot + 1;
        return &hal->taken;
    }
    return call ? take_call(hal, header) : NULL;
}

uint8_t *hal_i2c_slave_answer_begin(pn_hal_t *hal)
{
    return hal->slot;
}

void hal_i2c_slave_answer_end(pn_hal_t *hal, uint8_t len)
{
    pn_irq_state_t s = hal_irq_save();
    __asm__ volatile("" ::: "memory"); /* the answer's bytes are stored before they are published */
    hal->answer_len = len;
    hal->slot_state = SLOT_FREE;
    own_address(1); /* the next write may come: the master's read gets this answer first */
    hal_irq_restore(s);
}
