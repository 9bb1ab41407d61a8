/* pn_codec.h: the board wire protocol in C99 - CRC-16, COBS, frame building and parsing, and the
 * incremental frame decoder. The same bytes and the same decisions as protocol/codec.py.
 *
 * No dynamic memory, no globals, no clock: all state lives in structs the caller owns, so any number of
 * decoders (one per link) can run side by side and an interrupt handler can feed one a byte at a time.
 *
 * Frame on the wire: COBS(body) 0x00, body = [address][type][seq][length][payload][CRC-16 big-endian],
 * at most PNEUMO_MAX_WIRE_FRAME bytes. Register values travel as 4 bytes big-endian. */
#ifndef PN_CODEC_H
#define PN_CODEC_H

#include "pn_wire.h"

/* ---- CRC-16 and COBS -------------------------------------------------------------------------------- */

/* The CRC register after `len` bytes from PNEUMO_CRC_INIT, before the final XOR. Over an intact body
 * including its own CRC this is PNEUMO_CRC_RESIDUE. */
uint16_t pn_crc_register(const uint8_t *data, uint8_t len);
/* The CRC sent after a frame's header and payload: pn_crc_register(...) ^ PNEUMO_CRC_XOROUT. */
uint16_t pn_crc16(const uint8_t *data, uint8_t len);

/* COBS-encode `len` (< 254) bytes of src into dst (len + 1 bytes); no delimiter. Returns len + 1. */
uint8_t pn_cobs_encode(const uint8_t *src, uint8_t len, uint8_t *dst);
/* COBS-decode `len` bytes (no delimiter) in place; the result is at most len - 1 bytes. Returns the
 * decoded length, or -1 if the bytes are not valid COBS (a zero byte, or a block past the end). */
int16_t pn_cobs_decode_in_place(uint8_t *buf, uint8_t len);

/* ---- big-endian fields -------------------------------------------------------------------------------- */

uint16_t pn_get_u16(const uint8_t *src);
uint32_t pn_get_u32(const uint8_t *src);
void pn_put_u16(uint8_t *dst, uint16_t value);
void pn_put_u32(uint8_t *dst, uint32_t value);

/* ---- frame errors ----------------------------------------------------------------------------------- */

/* Why a frame was dropped: protocol.codec.FrameErrorKind, numbered in pneumo_protocol.h (PNEUMO_FE_*). */
enum {
    PN_FRAME_OK = 0,
    PN_FE_COBS_ERROR = PNEUMO_FE_COBS_ERROR,
    PN_FE_TOO_SHORT = PNEUMO_FE_TOO_SHORT,
    PN_FE_BAD_CRC = PNEUMO_FE_BAD_CRC,
    PN_FE_LENGTH_MISMATCH = PNEUMO_FE_LENGTH_MISMATCH,       /* CRC good, the length byte disagrees */
    PN_FE_OVERSIZE = PNEUMO_FE_OVERSIZE,                     /* over PNEUMO_MAX_ENCODED_FRAME bytes */
    PN_FE_UNKNOWN_MESSAGE = PNEUMO_FE_UNKNOWN_MESSAGE,       /* intact, type unknown or not accepted */
    PN_FE_BAD_PAYLOAD_LENGTH = PNEUMO_FE_BAD_PAYLOAD_LENGTH, /* intact, payload length or item count */
    PN_FE_BAD_ADDRESS = PNEUMO_FE_BAD_ADDRESS,               /* intact, address not valid for the type */
    PN_FE_BAD_FIELD = PNEUMO_FE_BAD_FIELD,                   /* intact, a field out of its range */
    PN_FE_KIND_COUNT = PNEUMO_FE_KIND_COUNT
};

/* "cobs_error", "too_short", ...; "ok" for PN_FRAME_OK, "?" for anything else (pneumo_frame_error_name). */
const char *pn_frame_error_name(uint8_t kind);

/* ---- parsed frames ---------------------------------------------------------------------------------- */

/* One intact frame, as a view into the bytes it was parsed from (valid until those bytes change). The
 * parse has checked every field, so the accessors below cannot fail for i < count. */
typedef struct {
    uint8_t address;
    uint8_t type;
    uint8_t seq;
    uint8_t payload_len;
    uint8_t count;            /* items: registers, pairs, entries, boards or samples (0 otherwise) */
    const uint8_t *payload;
} pn_frame_t;

typedef struct {
    uint8_t reg;
    uint32_t raw;             /* the 4 wire bytes; two's complement unless the register is u32 */
} pn_regval_t;

typedef struct {
    uint8_t board;
    uint8_t reg;
    uint32_t raw;
} pn_sync_entry_t;

typedef struct {
    uint8_t board;
    int16_t position;         /* encoder counts */
    int16_t force;            /* ADC count n_p */
    int16_t pwm;
    int16_t setpoint;
    uint8_t mode;
    uint8_t status;
    uint8_t faults;
} pn_sample_t;

typedef struct {
    uint8_t protocol_major;
    uint8_t protocol_minor;
    uint8_t device_kind;
    uint8_t firmware_major;
    uint8_t firmware_minor;
    uint8_t firmware_patch;
    uint32_t board_id;
    uint16_t capabilities;
} pn_identity_t;

/* Message types a decoder accepts; others give PN_FE_UNKNOWN_MESSAGE. */
enum { PN_ACCEPT_ALL = 0, PN_ACCEPT_REQUESTS = 1 };

/* Whether the message type is one of the protocol's (any direction). */
uint8_t pn_known_type(uint8_t type);
/* Whether an address is a device (bridge, fixture or actuator board). */
uint8_t pn_is_device_address(uint8_t address);

/* Parse one frame body (after COBS, `size` bytes). Returns PN_FRAME_OK with *frame filled, or a PN_FE_*
 * kind; *frame's address, type and seq are then set when *has_header (the CRC was good). */
uint8_t pn_parse_body(const uint8_t *body, uint8_t size, uint8_t accept, pn_frame_t *frame,
                      uint8_t *has_header);

/* The ErrorReply code a device answers a dropped frame with, or 0 for no reply (only intact frames at an
 * address a reply can carry are answered): protocol.codec.FrameError.reply_code. */
uint8_t pn_reply_code(uint8_t kind, uint8_t has_header, uint8_t address);

uint8_t pn_frame_reg(const pn_frame_t *f, uint8_t i);                      /* ReadRequest */
void pn_frame_pair(const pn_frame_t *f, uint8_t i, pn_regval_t *out);      /* ReadReply, WriteRequest */
void pn_frame_sync_entry(const pn_frame_t *f, uint8_t i, pn_sync_entry_t *out);
uint32_t pn_frame_sync_at_tick(const pn_frame_t *f);
uint16_t pn_frame_stream_period(const pn_frame_t *f);
uint8_t pn_frame_board(const pn_frame_t *f, uint8_t i);                    /* StreamConfig, KeepAlive */
uint32_t pn_frame_tick(const pn_frame_t *f);                               /* WriteReply, Telemetry */
void pn_frame_sample(const pn_frame_t *f, uint8_t i, pn_sample_t *out);    /* Telemetry */
void pn_frame_identity(const pn_frame_t *f, pn_identity_t *out);           /* IdentifyReply */
void pn_frame_error(const pn_frame_t *f, uint8_t *code, uint8_t *reg, uint8_t *board); /* ErrorReply */

/* ---- building frames ---------------------------------------------------------------------------------- */

/* A frame under construction: the body is assembled in place, then COBS-encoded into a wire buffer. */
typedef struct {
    uint8_t body[PNEUMO_MAX_BODY];
    uint8_t len;              /* header + payload bytes so far */
    uint8_t overflow;         /* a put did not fit: pn_writer_finish gives 0 */
} pn_writer_t;

void pn_writer_begin(pn_writer_t *w, uint8_t address, uint8_t type, uint8_t seq);
void pn_writer_u8(pn_writer_t *w, uint8_t value);
void pn_writer_u16(pn_writer_t *w, uint16_t value);
void pn_writer_u32(pn_writer_t *w, uint32_t value);
/* Length byte, CRC, COBS and delimiter into out (PNEUMO_MAX_WIRE_FRAME bytes). Returns the wire length,
 * or 0 if the payload overflowed. */
uint8_t pn_writer_finish(pn_writer_t *w, uint8_t *out);

/* Whole messages straight into a wire buffer (PNEUMO_MAX_WIRE_FRAME bytes); each returns the wire length,
 * or 0 if an item count is outside the message's limits. */
uint8_t pn_encode_identify_request(uint8_t *out, uint8_t address, uint8_t seq);
uint8_t pn_encode_identify_reply(uint8_t *out, uint8_t address, uint8_t seq, const pn_identity_t *id);
uint8_t pn_encode_read_request(uint8_t *out, uint8_t address, uint8_t seq, const uint8_t *regs, uint8_t n);
uint8_t pn_encode_pairs(uint8_t *out, uint8_t address, uint8_t type, uint8_t seq, const pn_regval_t *pairs,
                        uint8_t n);          /* ReadReply or WriteRequest */
uint8_t pn_encode_write_reply(uint8_t *out, uint8_t address, uint8_t seq, uint32_t tick);
uint8_t pn_encode_error_reply(uint8_t *out, uint8_t address, uint8_t seq, uint8_t code, uint8_t reg,
                              uint8_t board);
uint8_t pn_encode_sync_write(uint8_t *out, uint8_t seq, uint32_t at_tick, const pn_sync_entry_t *entries,
                             uint8_t n);
uint8_t pn_encode_stream_config(uint8_t *out, uint8_t seq, uint16_t period, const uint8_t *boards,
                                uint8_t n);
uint8_t pn_encode_keepalive(uint8_t *out, uint8_t seq, const uint8_t *boards, uint8_t n);
uint8_t pn_encode_telemetry(uint8_t *out, uint8_t seq, uint32_t tick, const pn_sample_t *samples,
                            uint8_t n);

/* ---- the incremental decoder -------------------------------------------------------------------------- */

typedef struct {
    uint32_t frames_ok;
    uint32_t crc_errors;      /* PN_FE_BAD_CRC */
    uint32_t framing_errors;  /* every other kind */
    uint32_t bytes_in;
} pn_decoder_stats_t;

typedef struct {
    uint8_t buf[PNEUMO_MAX_ENCODED_FRAME];
    uint8_t len;
    uint8_t discarding;
    uint8_t accept;
    uint32_t discarded;       /* bytes of an oversize run so far (saturates) */
    pn_decoder_stats_t stats;
} pn_decoder_t;

/* What one delimited frame gave: a message (kind PN_FRAME_OK, frame valid until the next push) or a
 * dropped frame (kind PN_FE_*; frame's address, type, seq valid if has_header). */
typedef struct {
    uint8_t kind;
    uint8_t has_header;
    uint8_t reply_code;       /* ErrorReply code to answer a dropped frame with, or 0 */
    uint32_t size;            /* bytes the frame took, its delimiter included */
    pn_frame_t frame;
} pn_event_t;

void pn_decoder_init(pn_decoder_t *d, uint8_t accept);
/* Drop any partial frame; counters are kept. */
void pn_decoder_reset(pn_decoder_t *d);
/* One byte in. Returns 1 when it completed a frame (*ev filled), 0 otherwise (a lone delimiter gives
 * nothing). Never fails; holds at most PNEUMO_MAX_ENCODED_FRAME bytes. */
uint8_t pn_decoder_push(pn_decoder_t *d, uint8_t byte, pn_event_t *ev);
/* Bytes in until the first event or the end: returns the bytes consumed; *got_event tells which. */
uint16_t pn_decoder_feed(pn_decoder_t *d, const uint8_t *data, uint16_t len, pn_event_t *ev,
                         uint8_t *got_event);
/* Bytes held of a frame not yet delimited. */
uint8_t pn_decoder_pending(const pn_decoder_t *d);

#endif /* PN_CODEC_H */
