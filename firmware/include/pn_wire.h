/* pn_wire.h: the wire-format numbers the firmware is built on, from the generated pneumo_protocol.h.
 *
 * Everything comes from the generated header (one source: protocol/). The block below only exists while
 * the header generated from protocol/ still describes protocol 1: it states the protocol 2 frame
 * (payload-length byte, CRC-16/GENIBUS, KEEPALIVE, OTHER_HOST) so the firmware can be built and tested
 * against the protocol 2 specification before the Python side speaks it. */
#ifndef PN_WIRE_H
#define PN_WIRE_H

#include "pneumo_protocol.h"
#include "pn_port.h"

#if PNEUMO_PROTOCOL_MAJOR == 1
#undef PNEUMO_PROTOCOL_MAJOR
#undef PNEUMO_HEADER_SIZE
#undef PNEUMO_MIN_BODY
#undef PNEUMO_MAX_PAYLOAD
#undef PNEUMO_MAX_STREAM_BOARDS
#undef PNEUMO_CRC_XOROUT
#undef PNEUMO_CRC_CHECK
#undef PNEUMO_CRC_RESIDUE
#define PNEUMO_PROTOCOL_MAJOR 2
#define PNEUMO_HEADER_SIZE 4
#define PNEUMO_MIN_BODY 6
#define PNEUMO_MAX_PAYLOAD 56
#define PNEUMO_MAX_STREAM_BOARDS 54
#define PNEUMO_CRC_XOROUT 0xFFFFu
#define PNEUMO_CRC_CHECK 0xD64Eu
#define PNEUMO_CRC_RESIDUE 0x1D0Fu
#define PNEUMO_MSG_KEEPALIVE 0x06u
#define PNEUMO_ERR_OTHER_HOST 0x10u
#define PNEUMO_MAX_KEEPALIVE_BOARDS 54
#endif

#ifndef PNEUMO_LENGTH_OFFSET
#define PNEUMO_LENGTH_OFFSET 3
#endif
#ifndef PNEUMO_MAX_KEEPALIVE_BOARDS
#define PNEUMO_MAX_KEEPALIVE_BOARDS PNEUMO_MAX_STREAM_BOARDS
#endif

/* The decoder's buffer, the COBS in-place decode and every uint8_t length rely on these. */
PN_STATIC_ASSERT(PNEUMO_MAX_ENCODED_FRAME < 254, body_needs_one_cobs_block);
PN_STATIC_ASSERT(PNEUMO_HEADER_SIZE == PNEUMO_LENGTH_OFFSET + 1, length_byte_ends_the_header);
PN_STATIC_ASSERT(PNEUMO_MIN_BODY == PNEUMO_HEADER_SIZE + PNEUMO_CRC_SIZE, min_body);
PN_STATIC_ASSERT(PNEUMO_MAX_BODY == PNEUMO_HEADER_SIZE + PNEUMO_MAX_PAYLOAD + PNEUMO_CRC_SIZE, max_body);

#endif /* PN_WIRE_H */
