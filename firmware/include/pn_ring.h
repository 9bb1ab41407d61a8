/* pn_ring.h: a byte ring between one interrupt handler and the main loop.
 *
 * One side puts, the other gets; each side writes only its own index, and an index is one byte, which
 * every target reads and writes in one access, so neither side needs a critical section for a single
 * byte. The buffer and the indices are volatile: the compiler may neither keep them in registers across
 * the other side's interrupt nor move a byte's store past the index store that publishes it.
 *
 * A producer may also stage bytes before publishing them (pn_ring_stage, then pn_ring_commit or
 * pn_ring_discard): an I2C slave writes a transaction's bytes as they arrive and publishes the whole
 * transaction at its STOP, so the main loop never sees half of one. */
#ifndef PN_RING_H
#define PN_RING_H

#include "pn_port.h"

#ifndef PN_RING_BYTES
#define PN_RING_BYTES 128u
#endif
#define PN_RING_MASK (PN_RING_BYTES - 1u)

PN_STATIC_ASSERT(PN_RING_BYTES >= 2u && PN_RING_BYTES <= 256u && (PN_RING_BYTES & PN_RING_MASK) == 0u,
                 ring_size_is_a_power_of_two_that_fits_a_byte_index);

typedef struct {
    volatile uint8_t buf[PN_RING_BYTES];
    volatile uint8_t head;  /* producer: bytes before head are published */
    volatile uint8_t tail;  /* consumer: bytes from tail on are not yet taken */
    uint8_t staged;         /* producer only: the end of the bytes staged after head */
} pn_ring_t;

static inline void pn_ring_init(pn_ring_t *r)
{
    r->head = 0;
    r->tail = 0;
    r->staged = 0;
}

/* Published bytes waiting (consumer side; a producer may add more meanwhile). */
static inline uint8_t pn_ring_used(const pn_ring_t *r)
{
    return (uint8_t)((uint8_t)(r->head - r->tail) & PN_RING_MASK);
}

/* Bytes the producer can still stage (one slot stays empty, so full and empty differ). */
static inline uint8_t pn_ring_room(const pn_ring_t *r)
{
    return (uint8_t)(PN_RING_MASK - ((uint8_t)(r->staged - r->tail) & PN_RING_MASK));
}

/* Producer: stage one byte after those staged already; 0 (nothing changed) when the ring is full. */
static inline uint8_t pn_ring_stage(pn_ring_t *r, uint8_t byte)
{
    uint8_t at = r->staged;
    uint8_t next = (uint8_t)((at + 1u) & PN_RING_MASK);
    if (next == r->tail) {
        return 0;
    }
    r->buf[at] = byte;
    r->staged = next;
    return 1;
}

/* Producer: overwrite a staged byte `back` places after head (a record header written last). */
static inline void pn_ring_poke(pn_ring_t *r, uint8_t back, uint8_t byte)
{
    r->buf[(uint8_t)(r->head + back) & PN_RING_MASK] = byte;
}

/* Producer: publish everything staged. */
static inline void pn_ring_commit(pn_ring_t *r)
{
    r->head = r->staged;
}

/* Producer: drop what was staged since the last commit. */
static inline void pn_ring_discard(pn_ring_t *r)
{
    r->staged = r->head;
}

/* Producer: stage and publish one byte; 0 when the ring is full (the byte is lost). */
static inline uint8_t pn_ring_put(pn_ring_t *r, uint8_t byte)
{
    if (!pn_ring_stage(r, byte)) {
        return 0;
    }
    pn_ring_commit(r);
    return 1;
}

/* Consumer: the oldest published byte into *byte; 0 when none is waiting. */
static inline uint8_t pn_ring_get(pn_ring_t *r, uint8_t *byte)
{
    uint8_t at = r->tail;
    if (at == r->head) {
        return 0;
    }
    *byte = r->buf[at];
    r->tail = (uint8_t)((at + 1u) & PN_RING_MASK);
    return 1;
}

#endif /* PN_RING_H */
