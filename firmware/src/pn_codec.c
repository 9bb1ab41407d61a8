/* pn_codec.c: CRC-16, COBS, big-endian fields, frame parsing and building (see pn_codec.h). */
#include "pn_codec.h"

/* ---- CRC-16 ----------------------------------------------------------------------------------------- */

/* Four bits at a time through a 16-entry table: 32 bytes of flash, about half the cycles of the bitwise
 * loop on an 8-bit core, and the same function (poly 0x1021, not reflected). */
static const uint16_t crc_nibble[16] PN_FLASH = {
    0x0000u, 0x1021u, 0x2042u, 0x3063u, 0x4084u, 0x50A5u, 0x60C6u, 0x70E7u,
    0x8108u, 0x9129u, 0xA14Au, 0xB16Bu, 0xC18Cu, 0xD1ADu, 0xE1CEu, 0xF1EFu,
};
PN_STATIC_ASSERT(PNEUMO_CRC_POLY == 0x1021u, nibble_table_is_for_poly_0x1021);

uint16_t pn_crc_register(const uint8_t *data, uint8_t len)
{
    uint16_t crc = PNEUMO_CRC_INIT;
    uint8_t i;
    for (i = 0; i < len; i++) {
        uint8_t byte = data[i];
        crc = (uint16_t)((uint16_t)(crc << 4) ^ pn_flash_u16(&crc_nibble[(uint8_t)((crc >> 12) ^ (byte >> 4))]));
        crc = (uint16_t)((uint16_t)(crc << 4) ^ pn_flash_u16(&crc_nibble[(uint8_t)((crc >> 12) ^ (byte & 0x0Fu))]));
    }
    return crc;
}

uint16_t pn_crc16(const uint8_t *data, uint8_t len)
{
    return (uint16_t)(pn_crc_register(data, len) ^ PNEUMO_CRC_XOROUT);
}

/* ---- COBS ------------------------------------------------------------------------------------------- */

uint8_t pn_cobs_encode(const uint8_t *src, uint8_t len, uint8_t *dst)
{
    uint8_t code_at = 0;
    uint8_t code = 1;
    uint8_t write = 1;
    uint8_t i;
    for (i = 0; i < len; i++) {
        if (src[i] == 0u) {
            dst[code_at] = code;
            code_at = write++;
            code = 1;
        } else {
            dst[write++] = src[i];
            code++;
        }
    }
    dst[code_at] = code;
    return write;
}

int16_t pn_cobs_decode_in_place(uint8_t *buf, uint8_t len)
{
    uint8_t read = 0;
    uint8_t write = 0;
    while (read < len) {
        uint8_t code = buf[read];
        uint8_t i;
        if (code == 0u || (uint16_t)read + code > len) {
            return -1;
        }
        read++;
        for (i = 1; i < code; i++) {
            uint8_t byte = buf[read++];
            if (byte == 0u) {
                return -1;
            }
            buf[write++] = byte;
        }
        if (code != 0xFFu && read < len) {
            buf[write++] = 0;
        }
    }
    return (int16_t)write;
}

/* ---- big-endian fields ------------------------------------------------------------------------------ */

uint16_t pn_get_u16(const uint8_t *src)
{
    return (uint16_t)(((uint16_t)src[0] << 8) | src[1]);
}

uint32_t pn_get_u32(const uint8_t *src)
{
    return ((uint32_t)src[0] << 24) | ((uint32_t)src[1] << 16) | ((uint32_t)src[2] << 8) | (uint32_t)src[3];
}

void pn_put_u16(uint8_t *dst, uint16_t value)
{
    dst[0] = (uint8_t)(value >> 8);
    dst[1] = (uint8_t)value;
}

void pn_put_u32(uint8_t *dst, uint32_t value)
{
    dst[0] = (uint8_t)(value >> 24);
    dst[1] = (uint8_t)(value >> 16);
    dst[2] = (uint8_t)(value >> 8);
    dst[3] = (uint8_t)value;
}

/* ---- frame errors ----------------------------------------------------------------------------------- */

const char *pn_frame_error_name(uint8_t kind)
{
    return pneumo_frame_error_name(kind);
}

/* ---- parsing ---------------------------------------------------------------------------------------- */

uint8_t pn_known_type(uint8_t type)
{
    switch (type) {
    case PNEUMO_MSG_IDENTIFY_REQUEST:
    case PNEUMO_MSG_READ_REQUEST:
    case PNEUMO_MSG_WRITE_REQUEST:
    case PNEUMO_MSG_SYNC_WRITE:
    case PNEUMO_MSG_STREAM_CONFIG:
    case PNEUMO_MSG_KEEPALIVE:
    case PNEUMO_MSG_IDENTIFY_REPLY:
    case PNEUMO_MSG_READ_REPLY:
    case PNEUMO_MSG_WRITE_REPLY:
    case PNEUMO_MSG_ERROR_REPLY:
    case PNEUMO_MSG_TELEMETRY:
        return 1;
    default:
        return 0;
    }
}

uint8_t pn_is_device_address(uint8_t address)
{
    return (uint8_t)(address == PNEUMO_BRIDGE_ADDRESS || address == PNEUMO_FIXTURE_ADDRESS ||
                     (address >= PNEUMO_ACTUATOR_ADDRESS_MIN && address <= PNEUMO_ACTUATOR_ADDRESS_MAX));
}

static uint8_t reply_address_ok(uint8_t address)
{
    return (uint8_t)(address == PNEUMO_GENERAL_CALL_ADDRESS || pn_is_device_address(address));
}

/* Payload of `header` bytes then k items of `item` bytes: k, or -1. */
static int16_t items_after(uint8_t len, uint8_t header, uint8_t item)
{
    if (len < header || (uint8_t)(len - header) % item != 0u) {
        return -1;
    }
    return (int16_t)((uint8_t)(len - header) / item);
}

/* The checks of each message's constructor in protocol/messages.py, in the same order, so that a frame
 * with several faults is refused for the same one: a payload that does not split into items first, then
 * the address, then the item count, then the fields. */
static uint8_t parse_payload(pn_frame_t *f)
{
    uint8_t len = f->payload_len;
    uint8_t address = f->address;
    int16_t k;
    f->count = 0;
    switch (f->type) {
    case PNEUMO_MSG_IDENTIFY_REQUEST:
        if (len != 0u) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (!pn_is_device_address(address)) return PN_FE_BAD_ADDRESS;
        return PN_FRAME_OK;
    case PNEUMO_MSG_IDENTIFY_REPLY:
        if (len != PNEUMO_IDENTIFY_REPLY_SIZE) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (!pn_is_device_address(address)) return PN_FE_BAD_ADDRESS;
        return PN_FRAME_OK;
    case PNEUMO_MSG_READ_REQUEST:
        if (!pn_is_device_address(address)) return PN_FE_BAD_ADDRESS;
        if (len < 1u || len > PNEUMO_MAX_READ_REGISTERS) return PN_FE_BAD_PAYLOAD_LENGTH;
        f->count = len;
        return PN_FRAME_OK;
    case PNEUMO_MSG_READ_REPLY:
    case PNEUMO_MSG_WRITE_REQUEST:
        k = items_after(len, 0, PNEUMO_REGISTER_VALUE_SIZE);
        if (k < 0) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (!pn_is_device_address(address)) return PN_FE_BAD_ADDRESS;
        if (k < 1 || k > (f->type == PNEUMO_MSG_READ_REPLY ? PNEUMO_MAX_READ_REGISTERS : PNEUMO_MAX_WRITE_REGISTERS)) {
            return PN_FE_BAD_PAYLOAD_LENGTH;
        }
        f->count = (uint8_t)k;
        return PN_FRAME_OK;
    case PNEUMO_MSG_WRITE_REPLY:
        if (len != PNEUMO_WRITE_REPLY_SIZE) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (!reply_address_ok(address)) return PN_FE_BAD_ADDRESS;
        return PN_FRAME_OK;
    case PNEUMO_MSG_ERROR_REPLY:
        if (len != PNEUMO_ERROR_REPLY_SIZE) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (!reply_address_ok(address)) return PN_FE_BAD_ADDRESS;
        if (f->payload[0] == 0u) return PN_FE_BAD_FIELD; /* error code 0 is never sent */
        return PN_FRAME_OK;
    case PNEUMO_MSG_SYNC_WRITE:
        k = items_after(len, PNEUMO_SYNC_HEADER_SIZE, PNEUMO_SYNC_ENTRY_SIZE);
        if (k < 0) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (address != PNEUMO_GENERAL_CALL_ADDRESS) return PN_FE_BAD_ADDRESS;
        if (k < 1 || k > PNEUMO_MAX_SYNC_ENTRIES) return PN_FE_BAD_PAYLOAD_LENGTH;
        f->count = (uint8_t)k;
        return PN_FRAME_OK;
    case PNEUMO_MSG_STREAM_CONFIG:
        if (len < PNEUMO_STREAM_HEADER_SIZE) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (address != PNEUMO_BRIDGE_ADDRESS) return PN_FE_BAD_ADDRESS;
        if (len - PNEUMO_STREAM_HEADER_SIZE > PNEUMO_MAX_STREAM_BOARDS) return PN_FE_BAD_PAYLOAD_LENGTH;
        f->count = (uint8_t)(len - PNEUMO_STREAM_HEADER_SIZE);
        return PN_FRAME_OK;
    case PNEUMO_MSG_KEEPALIVE:
        if (len > PNEUMO_MAX_KEEPALIVE_BOARDS) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (address != PNEUMO_BRIDGE_ADDRESS) return PN_FE_BAD_ADDRESS;
        f->count = len;
        return PN_FRAME_OK;
    case PNEUMO_MSG_TELEMETRY:
        k = items_after(len, PNEUMO_TELEMETRY_HEADER_SIZE, PNEUMO_BOARD_SAMPLE_SIZE);
        if (k < 0) return PN_FE_BAD_PAYLOAD_LENGTH;
        if (address != PNEUMO_BRIDGE_ADDRESS) return PN_FE_BAD_ADDRESS;
        if (k > PNEUMO_MAX_TELEMETRY_SAMPLES) return PN_FE_BAD_PAYLOAD_LENGTH;
        f->count = (uint8_t)k;
        return PN_FRAME_OK;
    default:
        return PN_FE_UNKNOWN_MESSAGE;
    }
}

uint8_t pn_parse_body(const uint8_t *body, uint8_t size, uint8_t accept, pn_frame_t *frame,
                      uint8_t *has_header)
{
    *has_header = 0;
    frame->address = 0;
    frame->type = 0;
    frame->seq = 0;
    frame->payload_len = 0;
    frame->count = 0;
    frame->payload = body;
    if (size < PNEUMO_MIN_BODY) {
        return PN_FE_TOO_SHORT;
    }
    if (pn_crc_register(body, size) != PNEUMO_CRC_RESIDUE) {
        return PN_FE_BAD_CRC;
    }
    if (body[PNEUMO_LENGTH_OFFSET] != (uint8_t)(size - PNEUMO_MIN_BODY)) {
        return PN_FE_LENGTH_MISMATCH;
    }
    frame->address = body[0];
    frame->type = body[1];
    frame->seq = body[2];
    frame->payload_len = body[PNEUMO_LENGTH_OFFSET];
    frame->payload = body + PNEUMO_HEADER_SIZE;
    *has_header = 1;
    if (!pn_known_type(frame->type) || (accept == PN_ACCEPT_REQUESTS && frame->type >= 0x80u)) {
        return PN_FE_UNKNOWN_MESSAGE;
    }
    return parse_payload(frame);
}

uint8_t pn_reply_code(uint8_t kind, uint8_t has_header, uint8_t address)
{
    uint8_t code;
    switch (kind) {
    case PN_FE_UNKNOWN_MESSAGE: code = PNEUMO_ERR_UNKNOWN_MESSAGE; break;
    case PN_FE_BAD_PAYLOAD_LENGTH: code = PNEUMO_ERR_BAD_LENGTH; break;
    case PN_FE_BAD_ADDRESS: code = PNEUMO_ERR_BAD_ADDRESS; break;
    case PN_FE_BAD_FIELD: code = PNEUMO_ERR_BAD_VALUE; break;
    default: return 0;
    }
    if (!has_header || !reply_address_ok(address)) {
        return 0;
    }
    return code;
}

/* ---- accessors -------------------------------------------------------------------------------------- */

uint8_t pn_frame_reg(const pn_frame_t *f, uint8_t i)
{
    return f->payload[i];
}

void pn_frame_pair(const pn_frame_t *f, uint8_t i, pn_regval_t *out)
{
    const uint8_t *p = f->payload + (uint16_t)i * PNEUMO_REGISTER_VALUE_SIZE;
    out->reg = p[0];
    out->raw = pn_get_u32(p + 1);
}

void pn_frame_sync_entry(const pn_frame_t *f, uint8_t i, pn_sync_entry_t *out)
{
    const uint8_t *p = f->payload + PNEUMO_SYNC_HEADER_SIZE + (uint16_t)i * PNEUMO_SYNC_ENTRY_SIZE;
    out->board = p[0];
    out->reg = p[1];
    out->raw = pn_get_u32(p + 2);
}

uint32_t pn_frame_sync_at_tick(const pn_frame_t *f)
{
    return pn_get_u32(f->payload);
}

uint16_t pn_frame_stream_period(const pn_frame_t *f)
{
    return pn_get_u16(f->payload);
}

uint8_t pn_frame_board(const pn_frame_t *f, uint8_t i)
{
    return f->payload[(f->type == PNEUMO_MSG_STREAM_CONFIG ? PNEUMO_STREAM_HEADER_SIZE : 0) + i];
}

uint32_t pn_frame_tick(const pn_frame_t *f)
{
    return pn_get_u32(f->payload);
}

static int16_t get_i16(const uint8_t *p)
{
    uint16_t raw = pn_get_u16(p);
    return (raw & 0x8000u) ? (int16_t)(-(int16_t)(uint16_t)(~raw) - 1) : (int16_t)raw;
}

void pn_frame_sample(const pn_frame_t *f, uint8_t i, pn_sample_t *out)
{
    const uint8_t *p = f->payload + PNEUMO_TELEMETRY_HEADER_SIZE + (uint16_t)i * PNEUMO_BOARD_SAMPLE_SIZE;
    out->board = p[0];
    out->position = get_i16(p + 1);
    out->force = get_i16(p + 3);
    out->pwm = get_i16(p + 5);
    out->setpoint = get_i16(p + 7);
    out->mode = p[9];
    out->status = p[10];
    out->faults = p[11];
}

void pn_frame_identity(const pn_frame_t *f, pn_identity_t *out)
{
    const uint8_t *p = f->payload;
    out->protocol_major = p[0];
    out->protocol_minor = p[1];
    out->device_kind = p[2];
    out->firmware_major = p[3];
    out->firmware_minor = p[4];
    out->firmware_patch = p[5];
    out->board_id = pn_get_u32(p + 6);
    out->capabilities = pn_get_u16(p + 10);
}

void pn_frame_error(const pn_frame_t *f, uint8_t *code, uint8_t *reg, uint8_t *board)
{
    *code = f->payload[0];
    *reg = f->payload[1];
    *board = f->payload[2];
}

/* ---- building --------------------------------------------------------------------------------------- */

void pn_writer_begin(pn_writer_t *w, uint8_t address, uint8_t type, uint8_t seq)
{
    w->body[0] = address;
    w->body[1] = type;
    w->body[2] = seq;
    w->body[PNEUMO_LENGTH_OFFSET] = 0;
    w->len = PNEUMO_HEADER_SIZE;
    w->overflow = 0;
}

void pn_writer_u8(pn_writer_t *w, uint8_t value)
{
    if (w->len >= PNEUMO_HEADER_SIZE + PNEUMO_MAX_PAYLOAD) {
        w->overflow = 1;
        return;
    }
    w->body[w->len++] = value;
}

void pn_writer_u16(pn_writer_t *w, uint16_t value)
{
    pn_writer_u8(w, (uint8_t)(value >> 8));
    pn_writer_u8(w, (uint8_t)value);
}

void pn_writer_u32(pn_writer_t *w, uint32_t value)
{
    pn_writer_u16(w, (uint16_t)(value >> 16));
    pn_writer_u16(w, (uint16_t)value);
}

uint8_t pn_writer_finish(pn_writer_t *w, uint8_t *out)
{
    uint16_t crc;
    uint8_t n;
    if (w->overflow) {
        return 0;
    }
    w->body[PNEUMO_LENGTH_OFFSET] = (uint8_t)(w->len - PNEUMO_HEADER_SIZE);
    crc = pn_crc16(w->body, w->len);
    w->body[w->len] = (uint8_t)(crc >> 8);
    w->body[w->len + 1] = (uint8_t)crc;
    n = pn_cobs_encode(w->body, (uint8_t)(w->len + PNEUMO_CRC_SIZE), out);
    out[n++] = PNEUMO_FRAME_DELIMITER;
    return n;
}

uint8_t pn_encode_identify_request(uint8_t *out, uint8_t address, uint8_t seq)
{
    pn_writer_t w;
    pn_writer_begin(&w, address, PNEUMO_MSG_IDENTIFY_REQUEST, seq);
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_identify_reply(uint8_t *out, uint8_t address, uint8_t seq, const pn_identity_t *id)
{
    pn_writer_t w;
    pn_writer_begin(&w, address, PNEUMO_MSG_IDENTIFY_REPLY, seq);
    pn_writer_u8(&w, id->protocol_major);
    pn_writer_u8(&w, id->protocol_minor);
    pn_writer_u8(&w, id->device_kind);
    pn_writer_u8(&w, id->firmware_major);
    pn_writer_u8(&w, id->firmware_minor);
    pn_writer_u8(&w, id->firmware_patch);
    pn_writer_u32(&w, id->board_id);
    pn_writer_u16(&w, id->capabilities);
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_read_request(uint8_t *out, uint8_t address, uint8_t seq, const uint8_t *regs, uint8_t n)
{
    pn_writer_t w;
    uint8_t i;
    if (n < 1u || n > PNEUMO_MAX_READ_REGISTERS) {
        return 0;
    }
    pn_writer_begin(&w, address, PNEUMO_MSG_READ_REQUEST, seq);
    for (i = 0; i < n; i++) {
        pn_writer_u8(&w, regs[i]);
    }
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_pairs(uint8_t *out, uint8_t address, uint8_t type, uint8_t seq, const pn_regval_t *pairs,
                        uint8_t n)
{
    pn_writer_t w;
    uint8_t i;
    if (n < 1u || n > PNEUMO_MAX_WRITE_REGISTERS) {
        return 0;
    }
    pn_writer_begin(&w, address, type, seq);
    for (i = 0; i < n; i++) {
        pn_writer_u8(&w, pairs[i].reg);
        pn_writer_u32(&w, pairs[i].raw);
    }
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_write_reply(uint8_t *out, uint8_t address, uint8_t seq, uint32_t tick)
{
    pn_writer_t w;
    pn_writer_begin(&w, address, PNEUMO_MSG_WRITE_REPLY, seq);
    pn_writer_u32(&w, tick);
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_error_reply(uint8_t *out, uint8_t address, uint8_t seq, uint8_t code, uint8_t reg,
                              uint8_t board)
{
    pn_writer_t w;
    pn_writer_begin(&w, address, PNEUMO_MSG_ERROR_REPLY, seq);
    pn_writer_u8(&w, code);
    pn_writer_u8(&w, reg);
    pn_writer_u8(&w, board);
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_sync_write(uint8_t *out, uint8_t seq, uint32_t at_tick, const pn_sync_entry_t *entries,
                             uint8_t n)
{
    pn_writer_t w;
    uint8_t i;
    if (n < 1u || n > PNEUMO_MAX_SYNC_ENTRIES) {
        return 0;
    }
    pn_writer_begin(&w, PNEUMO_GENERAL_CALL_ADDRESS, PNEUMO_MSG_SYNC_WRITE, seq);
    pn_writer_u32(&w, at_tick);
    for (i = 0; i < n; i++) {
        pn_writer_u8(&w, entries[i].board);
        pn_writer_u8(&w, entries[i].reg);
        pn_writer_u32(&w, entries[i].raw);
    }
    return pn_writer_finish(&w, out);
}

static uint8_t encode_board_list(uint8_t *out, uint8_t type, uint8_t seq, uint8_t has_period,
                                 uint16_t period, const uint8_t *boards, uint8_t n)
{
    pn_writer_t w;
    uint8_t i;
    pn_writer_begin(&w, PNEUMO_BRIDGE_ADDRESS, type, seq);
    if (has_period) {
        pn_writer_u16(&w, period);
    }
    for (i = 0; i < n; i++) {
        pn_writer_u8(&w, boards[i]);
    }
    return pn_writer_finish(&w, out);
}

uint8_t pn_encode_stream_config(uint8_t *out, uint8_t seq, uint16_t period, const uint8_t *boards,
                                uint8_t n)
{
    if (n > PNEUMO_MAX_STREAM_BOARDS) {
        return 0;
    }
    return encode_board_list(out, PNEUMO_MSG_STREAM_CONFIG, seq, 1, period, boards, n);
}

uint8_t pn_encode_keepalive(uint8_t *out, uint8_t seq, const uint8_t *boards, uint8_t n)
{
    if (n > PNEUMO_MAX_KEEPALIVE_BOARDS) {
        return 0;
    }
    return encode_board_list(out, PNEUMO_MSG_KEEPALIVE, seq, 0, 0, boards, n);
}

uint8_t pn_encode_telemetry(uint8_t *out, uint8_t seq, uint32_t tick, const pn_sample_t *samples,
                            uint8_t n)
{
    pn_writer_t w;
    uint8_t i;
    if (n > PNEUMO_MAX_TELEMETRY_SAMPLES) {
        return 0;
    }
    pn_writer_begin(&w, PNEUMO_BRIDGE_ADDRESS, PNEUMO_MSG_TELEMETRY, seq);
    pn_writer_u32(&w, tick);
    for (i = 0; i < n; i++) {
        const pn_sample_t *s = &samples[i];
        pn_writer_u8(&w, s->board);
        pn_writer_u16(&w, (uint16_t)s->position);
        pn_writer_u16(&w, (uint16_t)s->force);
        pn_writer_u16(&w, (uint16_t)s->pwm);
        pn_writer_u16(&w, (uint16_t)s->setpoint);
        pn_writer_u8(&w, s->mode);
        pn_writer_u8(&w, s->status);
        pn_writer_u8(&w, s->faults);
    }
    return pn_writer_finish(&w, out);
}
