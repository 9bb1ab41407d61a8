/* fuzz_decoder.c: the decoder and the frame accessors/encoders under attack.
 *
 * Built two ways, both with -fsanitize=address,undefined:
 *  - with clang -fsanitize=fuzzer: libFuzzer calls LLVMFuzzerTestOneInput with mutated inputs;
 *  - with -DPN_FUZZ_STANDALONE (any compiler): main() generates the inputs itself - random bytes, valid
 *    frames of every type mutated (bit flips, insertions, deletions), truncated and oversize runs,
 *    concatenations - and feeds multi-frame streams split at every point.
 *
 * Every input is decoded three ways (one byte at a time, one call, chunks chosen from the input) and the
 * event sequences must be equal; the bytes must be accounted for (event sizes + lone delimiters + pending
 * = bytes fed); every decoded message, rebuilt from its accessors with the encoders, must give back
 * exactly the wire bytes it was decoded from (COBS is canonical below 254 bytes). Any violation aborts,
 * which both harnesses report as a crash. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pn_codec.h"

#define MAX_EVENTS 4096

typedef struct {
    uint8_t kind;
    uint8_t has_header;
    uint8_t reply_code;
    uint8_t address;
    uint8_t type;
    uint8_t seq;
    uint32_t size;
} summary_t;

static void fail(const char *what)
{
    fprintf(stderr, "fuzz invariant violated: %s\n", what);
    abort();
}

/* Rebuild a decoded message from its accessors; must equal the wire bytes it came from. */
static uint8_t reencode(const pn_frame_t *f, uint8_t *out)
{
    uint8_t i;
    switch (f->type) {
    case PNEUMO_MSG_IDENTIFY_REQUEST:
        return pn_encode_identify_request(out, f->address, f->seq);
    case PNEUMO_MSG_IDENTIFY_REPLY: {
        pn_identity_t id;
        pn_frame_identity(f, &id);
        return pn_encode_identify_reply(out, f->address, f->seq, &id);
    }
    case PNEUMO_MSG_READ_REQUEST: {
        uint8_t regs[PNEUMO_MAX_PAYLOAD];
        for (i = 0; i < f->count; i++) regs[i] = pn_frame_reg(f, i);
        return pn_encode_read_request(out, f->address, f->seq, regs, f->count);
    }
    case PNEUMO_MSG_READ_REPLY:
    case PNEUMO_MSG_WRITE_REQUEST: {
        pn_regval_t pairs[PNEUMO_MAX_WRITE_REGISTERS];
        if (f->count > PNEUMO_MAX_WRITE_REGISTERS) fail("pair count");
        for (i = 0; i < f->count; i++) pn_frame_pair(f, i, &pairs[i]);
        return pn_encode_pairs(out, f->address, f->type, f->seq, pairs, f->count);
    }
    case PNEUMO_MSG_WRITE_REPLY:
        return pn_encode_write_reply(out, f->address, f->seq, pn_frame_tick(f));
    case PNEUMO_MSG_ERROR_REPLY: {
        uint8_t code, reg, board;
        pn_frame_error(f, &code, &reg, &board);
        return pn_encode_error_reply(out, f->address, f->seq, code, reg, board);
    }
    case PNEUMO_MSG_SYNC_WRITE: {
        pn_sync_entry_t entries[PNEUMO_MAX_SYNC_ENTRIES];
        if (f->count > PNEUMO_MAX_SYNC_ENTRIES) fail("entry count");
        for (i = 0; i < f->count; i++) pn_frame_sync_entry(f, i, &entries[i]);
        return pn_encode_sync_write(out, f->seq, pn_frame_sync_at_tick(f), entries, f->count);
    }
    case PNEUMO_MSG_STREAM_CONFIG:
    case PNEUMO_MSG_KEEPALIVE: {
        uint8_t boards[PNEUMO_MAX_PAYLOAD];
        for (i = 0; i < f->count; i++) boards[i] = pn_frame_board(f, i);
        if (f->type == PNEUMO_MSG_KEEPALIVE) return pn_encode_keepalive(out, f->seq, boards, f->count);
        return pn_encode_stream_config(out, f->seq, pn_frame_stream_period(f), boards, f->count);
    }
    case PNEUMO_MSG_TELEMETRY: {
        pn_sample_t samples[PNEUMO_MAX_TELEMETRY_SAMPLES];
        if (f->count > PNEUMO_MAX_TELEMETRY_SAMPLES) fail("sample count");
        for (i = 0; i < f->count; i++) pn_frame_sample(f, i, &samples[i]);
        return pn_encode_telemetry(out, f->seq, pn_frame_tick(f), samples, f->count);
    }
    default:
        fail("decoded an unknown type");
        return 0;
    }
}

/* Decode `data` feeding chunks of the lengths `chunk(i)` gives; record the events. Returns their count. */
static size_t decode(const uint8_t *data, size_t size, uint8_t accept, size_t (*chunk)(size_t, size_t),
                     summary_t *events)
{
    pn_decoder_t d;
    pn_event_t ev;
    size_t at = 0;
    size_t n = 0;
    size_t zeros = 0;
    uint64_t accounted = 0;
    size_t call = 0;
    size_t i;
    pn_decoder_init(&d, accept);
    for (i = 0; i < size; i++) zeros += data[i] == 0u;
    while (at < size) {
        size_t want = chunk(call++, size - at);
        size_t end = at + want;
        while (at < end) {
            uint8_t got;
            uint16_t take = (uint16_t)((end - at) > 0xFFFFu ? 0xFFFFu : (end - at));
            uint16_t used = pn_decoder_feed(&d, data + at, take, &ev, &got);
            if (used == 0u || used > take) fail("feed consumed nothing or too much");
            at += used;
            if (!got) continue;
            if (n == MAX_EVENTS) fail("too many events");
            if (ev.kind >= PN_FE_KIND_COUNT) fail("kind out of range");
            if (ev.size == 0u || ev.size > at) fail("event size");
            if (ev.reply_code && !ev.has_header) fail("reply without a trusted header");
            if (ev.kind == PN_FRAME_OK) {
                uint8_t wire[PNEUMO_MAX_WIRE_FRAME];
                uint8_t len = reencode(&ev.frame, wire);
                if (len == 0u || len != ev.size) fail("re-encoded length differs");
                if (memcmp(wire, data + at - len, len) != 0) fail("re-encoded bytes differ");
            }
            events[n].kind = ev.kind;
            events[n].has_header = ev.has_header;
            events[n].reply_code = ev.reply_code;
            events[n].address = ev.has_header ? ev.frame.address : 0;
            events[n].type = ev.has_header ? ev.frame.type : 0;
            events[n].seq = ev.has_header ? ev.frame.seq : 0;
            events[n].size = ev.size;
            accounted += ev.size;
            n++;
        }
    }
    if (pn_decoder_pending(&d) > PNEUMO_MAX_ENCODED_FRAME) fail("holds more than one frame");
    if (accounted + pn_decoder_pending(&d) + (d.discarding ? d.discarded : 0u) + (zeros - n) != size) {
        fail("bytes unaccounted");
    }
    if (d.stats.bytes_in != size) fail("bytes_in");
    if (d.stats.frames_ok + d.stats.crc_errors + d.stats.framing_errors != n) fail("stats");
    return n;
}

static size_t chunk_one(size_t call, size_t left) { (void)call; (void)left; return 1; }
static size_t chunk_all(size_t call, size_t left) { (void)call; return left; }
static const uint8_t *chunk_source;
static size_t chunk_source_len;
static size_t chunk_data(size_t call, size_t left)
{
    size_t want = chunk_source_len ? (size_t)chunk_source[call % chunk_source_len] % 17u + 1u : left;
    return want < left ? want : left;
}

static summary_t events_a[MAX_EVENTS];
static summary_t events_b[MAX_EVENTS];

static void check_same(size_t na, size_t nb)
{
    if (na != nb || memcmp(events_a, events_b, na * sizeof(summary_t)) != 0) {
        fail("the chunking changed the events");
    }
}

static void check_input(const uint8_t *data, size_t size)
{
    size_t reference;
    uint8_t accept = size ? (uint8_t)(data[0] & 1u) : PN_ACCEPT_ALL;
    reference = decode(data, size, accept, chunk_one, events_a);
    check_same(reference, decode(data, size, accept, chunk_all, events_b));
    chunk_source = data;
    chunk_source_len = size;
    check_same(reference, decode(data, size, accept, chunk_data, events_b));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > 4096) {
        return 0;
    }
    check_input(data, size);
    return 0;
}

#ifdef PN_FUZZ_STANDALONE
static size_t split_point;
static size_t chunk_split(size_t call, size_t left)
{
    if (call == 0u && split_point > 0u && split_point < left) return split_point;
    return left;
}

/* xorshift32: a deterministic stream of pseudo-random inputs from the seed given on the command line. */
static uint32_t rng_state = 0x9E3779B9u;
static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

/* One valid frame of a random type with random fields. */
static uint8_t valid_frame(uint8_t *out)
{
    uint8_t n = (uint8_t)(rng() % 12u);
    uint8_t i;
    switch (rng() % 11u) {
    case 0: return pn_encode_identify_request(out, (uint8_t)(0x08u + rng() % 0x70u), (uint8_t)rng());
    case 1: {
        pn_identity_t id = {2, 0, 1, 0, 1, 0, 0x1001u, 0x11Fu};
        id.board_id = rng();
        return pn_encode_identify_reply(out, 0x10u, (uint8_t)rng(), &id);
    }
    case 2: {
        uint8_t regs[11];
        for (i = 0; i < 11u; i++) regs[i] = (uint8_t)rng();
        return pn_encode_read_request(out, 0x10u, (uint8_t)rng(), regs, (uint8_t)(1u + n % 11u));
    }
    case 3:
    case 4: {
        pn_regval_t pairs[11];
        for (i = 0; i < 11u; i++) { pairs[i].reg = (uint8_t)rng(); pairs[i].raw = rng() >> (rng() % 32u); }
        return pn_encode_pairs(out, 0x10u, (rng() & 1u) ? PNEUMO_MSG_READ_REPLY : PNEUMO_MSG_WRITE_REQUEST,
                               (uint8_t)rng(), pairs, (uint8_t)(1u + n % 11u));
    }
    case 5: return pn_encode_write_reply(out, 0x10u, (uint8_t)rng(), rng());
    case 6: return pn_encode_error_reply(out, 0x10u, (uint8_t)rng(), (uint8_t)(1u + rng() % 16u), 0x13u, 0x10u);
    case 7: {
        pn_sync_entry_t e[8];
        for (i = 0; i < 8u; i++) { e[i].board = (uint8_t)(0x10u + i); e[i].reg = 0x13u; e[i].raw = rng(); }
        return pn_encode_sync_write(out, (uint8_t)rng(), rng() % 1000u, e, (uint8_t)(1u + n % 8u));
    }
    case 8: {
        uint8_t boards[54];
        for (i = 0; i < 54u; i++) boards[i] = (uint8_t)(0x10u + i);
        return pn_encode_stream_config(out, (uint8_t)rng(), (uint16_t)rng(), boards, (uint8_t)(rng() % 55u));
    }
    case 9: {
        uint8_t boards[54];
        for (i = 0; i < 54u; i++) boards[i] = (uint8_t)rng();
        return pn_encode_keepalive(out, (uint8_t)rng(), boards, (uint8_t)(rng() % 55u));
    }
    default: {
        pn_sample_t s[4];
        memset(s, 0, sizeof s);
        for (i = 0; i < 4u; i++) { s[i].board = (uint8_t)(0x10u + i); s[i].position = (int16_t)(rng() & 0x7FFFu); s[i].pwm = -255; }
        return pn_encode_telemetry(out, (uint8_t)rng(), rng(), s, (uint8_t)(n % 5u));
    }
    }
}

/* One generated input of the given class into buf; returns its length. */
static size_t generate(uint8_t *buf, size_t cap, unsigned klass)
{
    size_t len = 0;
    size_t i;
    switch (klass) {
    case 0: /* random bytes, zeros rarer than the rest so frames of every length occur */
        len = rng() % 200u;
        for (i = 0; i < len; i++) { uint8_t b = (uint8_t)rng(); buf[i] = (rng() % 8u) ? (uint8_t)(b | 1u) : b; }
        return len;
    case 1: /* a valid frame with flipped bits */
        len = valid_frame(buf);
        for (i = 0; i < 1u + rng() % 3u; i++) buf[rng() % len] ^= (uint8_t)(1u << (rng() % 8u));
        return len;
    case 2: /* a valid frame with a byte inserted or deleted */
        len = valid_frame(buf);
        if (rng() & 1u) {
            size_t at = rng() % len;
            memmove(buf + at + 1, buf + at, len - at);
            buf[at] = (uint8_t)rng();
            len++;
        } else {
            size_t at = rng() % len;
            memmove(buf + at, buf + at + 1, len - at - 1);
            len--;
        }
        return len;
    case 3: /* a truncated frame, then a good one */
        len = valid_frame(buf);
        len = rng() % len;
        buf[len++] = 0;
        return len + valid_frame(buf + len);
    case 4: /* an oversize run, then a good frame */
        len = 60u + rng() % 300u;
        for (i = 0; i < len; i++) buf[i] = (uint8_t)(rng() | 1u);
        buf[len++] = 0;
        return len + valid_frame(buf + len);
    case 5: { /* intact (good CRC) bodies with random fields: every refusal of an intact frame */
        static const uint8_t types[] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x81, 0x82, 0x83, 0x8E, 0x90, 0x07, 0x7F};
        static const uint8_t addresses[] = {0x00, 0x01, 0x10, 0x7E, 0x7F, 0x03, 0x77};
        uint8_t body[PNEUMO_MAX_BODY];
        static const uint8_t short_lengths[] = {0, 1, 3, 4, 5, 6, 10, 12, 16};
        uint8_t payload = (rng() & 1u) ? short_lengths[rng() % sizeof short_lengths]
                                       : (uint8_t)(rng() % (PNEUMO_MAX_PAYLOAD + 1u));
        uint16_t crc;
        body[0] = addresses[rng() % sizeof addresses];
        body[1] = types[rng() % sizeof types];
        body[2] = (uint8_t)rng();
        body[3] = (rng() % 8u) ? payload : (uint8_t)rng();
        for (i = 0; i < payload; i++) body[PNEUMO_HEADER_SIZE + i] = (rng() % 4u) ? (uint8_t)rng() : 0u;
        crc = pn_crc16(body, (uint8_t)(PNEUMO_HEADER_SIZE + payload));
        body[PNEUMO_HEADER_SIZE + payload] = (uint8_t)(crc >> 8);
        body[PNEUMO_HEADER_SIZE + payload + 1u] = (uint8_t)crc;
        len = pn_cobs_encode(body, (uint8_t)(PNEUMO_MIN_BODY + payload), buf);
        buf[len++] = 0;
        return len;
    }
    default: /* several valid frames back to back, some separated by flush delimiters */
        while (len + 2u * PNEUMO_MAX_WIRE_FRAME < cap && (rng() % 6u) != 0u) {
            len += valid_frame(buf + len);
            if ((rng() % 4u) == 0u) buf[len++] = 0;
        }
        return len;
    }
}

int main(int argc, char **argv)
{
    unsigned long count = argc > 1 ? strtoul(argv[1], NULL, 10) : 100000ul;
    unsigned long splits_every = argc > 3 ? strtoul(argv[3], NULL, 10) : 64ul;
    unsigned long i;
    unsigned long kinds[PN_FE_KIND_COUNT] = {0};
    unsigned k;
    static uint8_t buf[1024];
    if (argc > 2) rng_state = (uint32_t)strtoul(argv[2], NULL, 10) | 1u;
    for (i = 0; i < count; i++) {
        size_t len = generate(buf, sizeof buf, (unsigned)(i % 7u));
        check_input(buf, len);
        {
            size_t n = decode(buf, len, PN_ACCEPT_ALL, chunk_one, events_a);
            for (k = 0; k < n; k++) kinds[events_a[k].kind]++;
        }
        if (splits_every && i % splits_every == 0u) {
            /* every two-chunk split of this input gives the byte-at-a-time events */
            size_t reference = decode(buf, len, PN_ACCEPT_ALL, chunk_one, events_a);
            for (split_point = 1; split_point < len; split_point++) {
                check_same(reference, decode(buf, len, PN_ACCEPT_ALL, chunk_split, events_b));
            }
        }
    }
    printf("fuzz_inputs %lu crashes 0\n", count);
    for (k = 0; k < PN_FE_KIND_COUNT; k++) printf("events %s %lu\n", pn_frame_error_name((uint8_t)k), kinds[k]);
    return 0;
}
#endif
