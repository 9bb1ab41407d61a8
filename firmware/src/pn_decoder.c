/* pn_decoder.c: the incremental frame decoder (protocol.codec.Decoder, one byte at a time).
 *
 * The encoded bytes of the frame in progress are held in a buffer of one maximum frame; at its delimiter
 * they are COBS-decoded in place (the decoded body is always shorter than its encoding) and parsed. A run
 * longer than one frame is not stored: it is counted until its delimiter and reported once as oversize,
 * so garbage never costs more than the frame it hits and the decoder is back in sync at the next 0x00. */
#include "pn_codec.h"

void pn_decoder_init(pn_decoder_t *d, uint8_t accept)
{
    d->len = 0;
    d->discarding = 0;
    d->discarded = 0;
    d->accept = accept;
    d->stats.frames_ok = 0;
    d->stats.crc_errors = 0;
    d->stats.framing_errors = 0;
    d->stats.bytes_in = 0;
}

void pn_decoder_reset(pn_decoder_t *d)
{
    d->len = 0;
    d->discarding = 0;
    d->discarded = 0;
}

uint8_t pn_decoder_pending(const pn_decoder_t *d)
{
    return d->len;
}

static void count(pn_decoder_t *d, const pn_event_t *ev)
{
    if (ev->kind == PN_FRAME_OK) {
        d->stats.frames_ok++;
    } else if (ev->kind == PN_FE_BAD_CRC) {
        d->stats.crc_errors++;
    } else {
        d->stats.framing_errors++;
    }
}

static void decode_held(pn_decoder_t *d, pn_event_t *ev)
{
    int16_t body_len;
    ev->size = (uint32_t)d->len + 1u;
    ev->has_header = 0;
    body_len = pn_cobs_decode_in_place(d->buf, d->len);
    if (body_len < 0) {
        ev->kind = PN_FE_COBS_ERROR;
        ev->frame.address = 0;
        ev->frame.type = 0;
        ev->frame.seq = 0;
        ev->frame.payload_len = 0;
        ev->frame.count = 0;
        ev->frame.payload = d->buf;
    } else {
        ev->kind = pn_parse_body(d->buf, (uint8_t)body_len, d->accept, &ev->frame, &ev->has_header);
    }
    ev->reply_code = pn_reply_code(ev->kind, ev->has_header, ev->frame.address);
}

uint8_t pn_decoder_push(pn_decoder_t *d, uint8_t byte, pn_event_t *ev)
{
    if (d->stats.bytes_in != UINT32_MAX) {
        d->stats.bytes_in++;
    }
    if (byte != PNEUMO_FRAME_DELIMITER) {
        if (d->discarding) {
            if (d->discarded != UINT32_MAX) {
                d->discarded++;
            }
        } else if (d->len == PNEUMO_MAX_ENCODED_FRAME) {
            d->discarding = 1;
            d->discarded = (uint32_t)d->len + 1u;
            d->len = 0;
        } else {
            d->buf[d->len++] = byte;
        }
        return 0;
    }
    if (d->discarding) {
        ev->kind = PN_FE_OVERSIZE;
        ev->size = d->discarded == UINT32_MAX ? UINT32_MAX : d->discarded + 1u;
        ev->has_header = 0;
        ev->reply_code = 0;
        ev->frame.address = 0;
        ev->frame.type = 0;
        ev->frame.seq = 0;
        ev->frame.payload_len = 0;
        ev->frame.count = 0;
        ev->frame.payload = d->buf;
        d->discarding = 0;
        d->discarded = 0;
        count(d, ev);
        return 1;
    }
    if (d->len == 0u) {
        return 0; /* a lone delimiter flushes a receiver; it is not a frame */
    }
    decode_held(d, ev);
    d->len = 0;
    count(d, ev);
    return 1;
}

uint16_t pn_decoder_feed(pn_decoder_t *d, const uint8_t *data, uint16_t len, pn_event_t *ev,
                         uint8_t *got_event)
{
    uint16_t i;
    *got_event = 0;
    for (i = 0; i < len; i++) {
        if (pn_decoder_push(d, data[i], ev)) {
            *got_event = 1;
            return (uint16_t)(i + 1u);
        }
    }
    return len;
}
