/* pn_wire.h: the wire-format numbers the firmware is built on, all from the generated pneumo_protocol.h
 * (one source: protocol/), and the properties of them the code relies on, checked at compile time. */
#ifndef PN_WIRE_H
#define PN_WIRE_H

#include "pneumo_protocol.h"
#include "pn_port.h"

#if PNEUMO_PROTOCOL_MAJOR != 2
#error "this firmware speaks wire protocol 2: regenerate pneumo_protocol.h"
#endif

/* The decoder's buffer, the COBS in-place decode and every uint8_t length rely on these. */
PN_STATIC_ASSERT(PNEUMO_MAX_ENCODED_FRAME < 254, body_needs_one_cobs_block);
PN_STATIC_ASSERT(PNEUMO_HEADER_SIZE == PNEUMO_LENGTH_OFFSET + 1, length_byte_ends_the_header);
PN_STATIC_ASSERT(PNEUMO_MIN_BODY == PNEUMO_HEADER_SIZE + PNEUMO_CRC_SIZE, min_body);
PN_STATIC_ASSERT(PNEUMO_MAX_BODY == PNEUMO_HEADER_SIZE + PNEUMO_MAX_PAYLOAD + PNEUMO_CRC_SIZE, max_body);

#endif /* PN_WIRE_H */
