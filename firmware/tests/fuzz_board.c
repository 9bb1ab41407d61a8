/* fuzz_board.c: the actuator board, its I2C slave and the bridge under attack, on a bus of two boards.
 *
 * Built like fuzz_decoder.c, both ways with -fsanitize=address,undefined: with clang -fsanitize=fuzzer
 * (libFuzzer calls LLVMFuzzerTestOneInput), or with -DPN_FUZZ_STANDALONE (main() generates the inputs).
 *
 * An input is a script: each operation is a byte, then what it needs from the bytes after it.
 *  - raw I2C transactions to a board (any bytes), structured CHECK/APPLY (any count, any pairs), and
 *    general calls (TICK, LATENESS, STOP, anything);
 *  - control periods with any sensor values (the encoder may jump, the ADC take any count);
 *  - the bridge: raw host bytes, and intact host frames of every request type with fields from the input
 *    (any address, registers and values), which the fuzzer could not find behind their CRC by itself; its
 *    ticks, lateness and safe shutdown;
 *  - direct host writes to a board.
 * The bridge reaches the boards only through this file's HAL, which puts its transactions on the two
 * boards' I2C slave functions, as the emulated bus and a real one do.
 *
 * Invariants (a violation aborts, which both engines report as a crash): every answer fits its buffer and
 * its length byte says its size; a FORWARD answer is a reply body with a good CRC and a reply type; CHECK
 * and APPLY answer [2][code][register] or nothing; SAMPLE answers 12 bytes naming the board; a duty is
 * within -255..255 and the mode a mode; a direct write is refused for exactly the reason its check gives;
 * every frame the bridge sends is at most one wire frame, ends in the delimiter and decodes as an intact
 * frame of a type the bridge sends. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pn_board.h"
#include "pn_bridge.h"
#include "pn_hal.h"

#define BOARDS 2
#define FIRST_BOARD 0x10u

static void fail(const char *what)
{
    fprintf(stderr, "fuzz invariant violated: %s\n", what);
    abort();
}

/* ---- the bus and the HAL the bridge runs on ---------------------------------------------------------- */

struct pn_hal {
    pn_board_t *boards[BOARDS];
    int32_t encoder[BOARDS];
    int16_t adc[BOARDS];
    unsigned long frames;
};

static pn_board_t boards[BOARDS];
static pn_bridge_t bridge;
static struct pn_hal hal;
static unsigned long stats_answers, stats_frames, stats_ticks, stats_accepted;

static void check_duty(int16_t duty, const pn_board_t *b)
{
    pn_sample_t s;
    if (duty < -255 || duty > 255) fail("duty outside -255..255");
    pn_board_sample(b, &s);
    if (s.mode > PNEUMO_MODE_EXCITATION) fail("mode outside the modes");
    if (s.pwm != duty) fail("the sample's PWM is not the duty just applied");
}

static void period(uint8_t i)
{
    check_duty(fw_tick(&boards[i], hal.encoder[i], hal.adc[i]), &boards[i]);
    stats_ticks++;
}

/* What a board answered to `tx`: checked against the transaction format (protocol/i2c.py). */
static void check_answer(uint8_t address, const uint8_t *tx, uint8_t tx_len, const uint8_t *rx, uint8_t n)
{
    if (n > PN_I2C_ANSWER_BUFFER) fail("answer longer than its buffer");
    if (n == 0u) {
        if (tx_len != 0u && tx[0] != PNEUMO_I2C_FEED) fail("no answer to a command that has one");
        return;
    }
    if (rx[0] != n - 1u) fail("answer length byte");
    if (rx[0] == 0u) return; /* not answered: malformed, or a body that failed its CRC */
    stats_answers++;
    switch (tx[0]) {
    case PNEUMO_I2C_FORWARD: {
        pn_frame_t f;
        uint8_t has_header;
        if (rx[0] < PNEUMO_MIN_BODY || rx[0] > PNEUMO_MAX_BODY) fail("FORWARD answer size");
        if (pn_crc_register(rx + 1, rx[0]) != PNEUMO_CRC_RESIDUE) fail("FORWARD answer CRC");
        if (pn_parse_body(rx + 1, rx[0], PN_ACCEPT_ALL, &f, &has_header) != PN_FRAME_OK) fail("FORWARD answer");
        if (!(f.type & 0x80u) || f.address != address) fail("FORWARD answer is not this board's reply");
        break;
    }
    case PNEUMO_I2C_SAMPLE:
        if (rx[0] != PNEUMO_BOARD_SAMPLE_SIZE || rx[1] != address) fail("SAMPLE answer");
        break;
    case PNEUMO_I2C_CHECK:
    case PNEUMO_I2C_APPLY:
        if (rx[0] != PNEUMO_I2C_WRITE_RESULT_SIZE) fail("CHECK/APPLY answer size");
        if (rx[1] == 0u && rx[2] != PNEUMO_NO_REGISTER) fail("an accepted CHECK/APPLY names a register");
        break;
    default:
        fail("an answer to an unknown command");
    }
}

static uint8_t board_at(uint8_t address)
{
    return (uint8_t)(address - FIRST_BOARD);
}

static uint8_t transfer(uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx)
{
    uint8_t n = pn_board_i2c_transfer(&boards[board_at(address)], tx, tx_len, rx);
    check_answer(address, tx, tx_len, rx, n);
    return n;
}

static void general_call(const uint8_t *data, uint8_t len)
{
    uint8_t i;
    for (i = 0; i < BOARDS; i++) {
        if (pn_board_i2c_general_call(&boards[i], data, len)) {
            period(i);
        }
    }
}

uint8_t hal_i2c_transfer(pn_hal_t *h, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                         uint8_t rx_len)
{
    uint8_t answer[PN_I2C_ANSWER_BUFFER];
    uint8_t n;
    (void)h;
    if (tx_len > PNEUMO_I2C_MAX_TRANSFER) fail("the bridge wrote more than a transfer");
    if (address == PNEUMO_GENERAL_CALL_ADDRESS) {
        general_call(tx, tx_len);
        return PN_I2C_ACK;
    }
    if (address < FIRST_BOARD || address >= FIRST_BOARD + BOARDS) {
        return PN_I2C_NACK;
    }
    n = transfer(address, tx, tx_len, answer);
    if (rx_len == 0u) {
        return PN_I2C_ACK;
    }
    if (n == 0u || answer[0] == 0u) {
        rx[0] = 0;
        return PN_I2C_TIMEOUT;
    }
    memcpy(rx, answer, n < rx_len ? n : rx_len);
    return PN_I2C_ACK;
}

uint8_t hal_uart_write(pn_hal_t *h, const uint8_t *data, uint8_t len)
{
    pn_decoder_t decoder;
    pn_event_t ev;
    uint8_t i;
    uint8_t got = 0;
    if (len == 0u || len > PNEUMO_MAX_WIRE_FRAME) fail("a frame for the host longer than a wire frame");
    if (data[len - 1u] != PNEUMO_FRAME_DELIMITER) fail("a frame for the host without its delimiter");
    pn_decoder_init(&decoder, PN_ACCEPT_ALL);
    for (i = 0; i < len; i++) {
        if (pn_decoder_push(&decoder, data[i], &ev)) {
            if (got || i + 1u != len) fail("a frame for the host holds more than one frame");
            got = 1;
        }
    }
    if (!got || ev.kind != PN_FRAME_OK) fail("a frame for the host does not decode");
    if (!(ev.frame.type & 0x80u)) fail("the bridge sent a request to the host");
    h->frames++;
    stats_frames++;
    return len;
}

pn_irq_state_t hal_irq_save(void) { return 0; }
void hal_irq_restore(pn_irq_state_t state) { (void)state; }
uint8_t hal_tick_take(pn_hal_t *h) { (void)h; return 0; }
uint16_t hal_time_us(pn_hal_t *h) { (void)h; return 0; }
void hal_idle(pn_hal_t *h) { (void)h; }
void hal_watchdog_feed(pn_hal_t *h) { (void)h; }
void hal_pwm_set(pn_hal_t *h, int16_t duty) { (void)h; (void)duty; }
int32_t hal_encoder_read(pn_hal_t *h) { return h->encoder[0]; }
int16_t hal_adc_read(pn_hal_t *h) { return h->adc[0]; }
uint8_t hal_uart_read(pn_hal_t *h, uint8_t *byte) { (void)h; (void)byte; return 0; }

/* ---- the script ---------------------------------------------------------------------------------------- */

typedef struct {
    const uint8_t *at;
    size_t left;
} input_t;

static uint8_t take(input_t *in)
{
    if (in->left == 0u) return 0;
    in->left--;
    return *in->at++;
}

static uint32_t take_u32(input_t *in)
{
    uint32_t v = take(in);
    v = v << 8 | take(in);
    v = v << 8 | take(in);
    return v << 8 | take(in);
}

/* A register of the actuator table most of the time (so writes get past UNKNOWN_REGISTER), any byte else. */
static uint8_t take_reg(input_t *in)
{
    uint8_t b = take(in);
    pn_reg_t entry;
    pn_reg_table_t table;
    table.regs = pn_act_regs;
    table.count = PN_ACT_REG_COUNT;
    if (b & 0x80u) return (uint8_t)(b & 0x7Fu);
    pn_reg_entry(&table, (uint8_t)(b % PN_ACT_REG_COUNT), &entry);
    return entry.address;
}

/* A value: small, near the edges, or any pattern. */
static uint32_t take_value(input_t *in)
{
    uint8_t how = take(in);
    uint32_t v = take_u32(in);
    switch (how % 4u) {
    case 0: return v % 64u;
    case 1: return (uint32_t)(int32_t)(int8_t)(v & 0xFFu);
    case 2: return v % 20000u;
    default: return v;
    }
}

static void raw_transfer(input_t *in)
{
    uint8_t tx[PNEUMO_I2C_MAX_TRANSFER];
    uint8_t rx[PN_I2C_ANSWER_BUFFER];
    uint8_t address = (uint8_t)(FIRST_BOARD + take(in) % BOARDS);
    uint8_t len = (uint8_t)(take(in) % (PNEUMO_I2C_MAX_TRANSFER + 1u));
    uint8_t i;
    for (i = 0; i < len; i++) tx[i] = take(in);
    if (len > 0u && (take(in) & 1u)) tx[0] = (uint8_t)(1u + tx[0] % 5u); /* a known command, often */
    (void)transfer(address, tx, len, rx);
}

static void pairs_transfer(input_t *in)
{
    uint8_t tx[PNEUMO_I2C_MAX_TRANSFER];
    uint8_t rx[PN_I2C_ANSWER_BUFFER];
    uint8_t address = (uint8_t)(FIRST_BOARD + take(in) % BOARDS);
    uint8_t count = (uint8_t)(take(in) % (PNEUMO_I2C_MAX_PAIRS + 3u));
    uint8_t len = 2;
    uint8_t i;
    tx[0] = (take(in) & 1u) ? PNEUMO_I2C_APPLY : PNEUMO_I2C_CHECK;
    tx[1] = count;
    for (i = 0; i < count && len + 5u <= PNEUMO_I2C_MAX_TRANSFER; i++) {
        tx[len] = take_reg(in);
        pn_put_u32(tx + len + 1, take_value(in));
        len = (uint8_t)(len + 5u);
    }
    (void)transfer(address, tx, len, rx);
}

static void call(input_t *in)
{
    uint8_t data[PNEUMO_I2C_MAX_TRANSFER];
    uint8_t len = (uint8_t)(take(in) % 12u);
    uint8_t i;
    for (i = 0; i < len; i++) data[i] = take(in);
    if (len > 0u) data[0] = (uint8_t)(PNEUMO_I2C_TICK + data[0] % 4u);
    general_call(data, len);
}

static void sensors_and_period(input_t *in)
{
    uint8_t i = (uint8_t)(take(in) % BOARDS);
    hal.encoder[i] += (int16_t)((uint16_t)take(in) << 8 | take(in)) / ((take(in) & 1u) ? 64 : 1);
    hal.adc[i] = (int16_t)((uint16_t)take(in) << 8 | take(in));
    if (take(in) & 1u) hal.adc[i] = (int16_t)(hal.adc[i] % 1024);
    period(i);
}

/* An intact host request (good CRC) with fields from the input, to the bridge. */
static void host_frame(input_t *in)
{
    static const uint8_t addresses[] = {PNEUMO_BRIDGE_ADDRESS, FIRST_BOARD, FIRST_BOARD + 1u, PNEUMO_FIXTURE_ADDRESS,
                                        0x33u};
    uint8_t wire[PNEUMO_MAX_WIRE_FRAME];
    uint8_t address = addresses[take(in) % sizeof addresses];
    uint8_t seq = take(in);
    uint8_t n = (uint8_t)(1u + take(in) % 11u);
    uint8_t len = 0;
    uint8_t i;
    switch (take(in) % 6u) {
    case 0:
        len = pn_encode_identify_request(wire, address, seq);
        break;
    case 1: {
        uint8_t regs[11];
        for (i = 0; i < n; i++) regs[i] = take_reg(in);
        len = pn_encode_read_request(wire, address, seq, regs, n);
        break;
    }
    case 2: {
        pn_regval_t pairs[11];
        for (i = 0; i < n; i++) {
            pairs[i].reg = take_reg(in);
            pairs[i].raw = take_value(in);
        }
        len = pn_encode_pairs(wire, address, PNEUMO_MSG_WRITE_REQUEST, seq, pairs, n);
        break;
    }
    case 3: {
        pn_sync_entry_t entries[8];
        uint8_t m = (uint8_t)(1u + n % 8u);
        for (i = 0; i < m; i++) {
            entries[i].board = (take(in) & 1u) ? FIRST_BOARD + (uint8_t)(take(in) % BOARDS) : take(in);
            entries[i].reg = take_reg(in);
            entries[i].raw = take_value(in);
        }
        len = pn_encode_sync_write(wire, seq, take(in) % 4u == 0u ? 0u : bridge.tick + take(in) % 8u, entries, m);
        break;
    }
    case 4: {
        uint8_t list[4];
        uint8_t m = (uint8_t)(take(in) % 4u);
        for (i = 0; i < m; i++) list[i] = (take(in) & 1u) ? (uint8_t)(FIRST_BOARD + i % BOARDS) : take(in);
        len = pn_encode_stream_config(wire, seq, (uint16_t)(take(in) % 4u), list, m);
        break;
    }
    default: {
        uint8_t list[4];
        uint8_t m = (uint8_t)(take(in) % 4u);
        for (i = 0; i < m; i++) list[i] = (take(in) & 1u) ? (uint8_t)(FIRST_BOARD + i % BOARDS) : take(in);
        len = pn_encode_keepalive(wire, seq, list, m);
        break;
    }
    }
    if (len > 0u) {
        pn_bridge_receive(&bridge, &hal, wire, len);
        if (take(in) % 4u == 0u) {
            pn_bridge_receive(&bridge, &hal, wire, len); /* a retry: answered from the reply cache */
        }
    }
}

static void host_bytes(input_t *in)
{
    uint8_t bytes[96];
    uint8_t len = (uint8_t)(take(in) % sizeof bytes);
    uint8_t i;
    for (i = 0; i < len; i++) bytes[i] = take(in);
    pn_bridge_receive(&bridge, &hal, bytes, len);
}

static void direct_write(input_t *in)
{
    pn_regval_t pairs[PNEUMO_MAX_WRITE_REGISTERS];
    uint8_t i = (uint8_t)(take(in) % BOARDS);
    uint8_t n = (uint8_t)(1u + take(in) % PNEUMO_MAX_WRITE_REGISTERS);
    uint8_t checked_reg = 0;
    uint8_t written_reg = 0;
    uint8_t k;
    uint8_t code;
    for (k = 0; k < n; k++) {
        pairs[k].reg = take_reg(in);
        pairs[k].raw = take_value(in);
    }
    code = pn_board_check_write(&boards[i], pairs, n, &checked_reg);
    if (pn_board_write(&boards[i], pairs, n, &written_reg) != code) fail("a write refused otherwise than checked");
    if (code != 0u && written_reg != checked_reg) fail("a write refused for another register than checked");
    stats_accepted += code == 0u;
}

static void reset_all(void)
{
    static const pn_board_identity_t identity = {0x50450010u, 0x011Fu, 1, 0, 0, 0, 0u};
    uint8_t i;
    memset(&hal, 0, sizeof hal);
    for (i = 0; i < BOARDS; i++) {
        pn_board_init(&boards[i], (uint8_t)(FIRST_BOARD + i), &identity);
        hal.boards[i] = &boards[i];
        hal.encoder[i] = 10000;
        hal.adc[i] = 124;
        pn_board_observe(&boards[i], hal.encoder[i], hal.adc[i]);
    }
    pn_bridge_init(&bridge, &hal, &identity);
    if (bridge.board_count != BOARDS) fail("the bridge's scan did not find both boards");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    input_t in;
    in.at = data;
    in.left = size;
    reset_all();
    while (in.left > 0u) {
        switch (take(&in) % 10u) {
        case 0: raw_transfer(&in); break;
        case 1: pairs_transfer(&in); break;
        case 2: call(&in); break;
        case 3: sensors_and_period(&in); break;
        case 4: host_frame(&in); break;
        case 5: host_frame(&in); break;
        case 6: host_bytes(&in); break;
        case 7: pn_bridge_tick(&bridge, &hal); break;
        case 8: direct_write(&in); break;
        default:
            if (take(&in) & 1u) {
                pn_bridge_set_lateness(&bridge, &hal, take_u32(&in), take_u32(&in));
            } else {
                pn_bridge_safe_shutdown(&bridge, &hal);
            }
            break;
        }
    }
    return 0;
}

#ifdef PN_FUZZ_STANDALONE
static uint32_t rng_state = 0x9E3779B9u;
static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

int main(int argc, char **argv)
{
    unsigned long count = argc > 1 ? strtoul(argv[1], NULL, 10) : 10000ul;
    unsigned long i;
    static uint8_t buf[2048];
    if (argc > 2) rng_state = (uint32_t)strtoul(argv[2], NULL, 10) | 1u;
    for (i = 0; i < count; i++) {
        size_t len = 16u + rng() % (sizeof buf - 16u);
        size_t k;
        for (k = 0; k < len; k++) buf[k] = (uint8_t)rng();
        (void)LLVMFuzzerTestOneInput(buf, len);
    }
    printf("fuzz_inputs %lu crashes 0\n", count);
    printf("answers %lu\nframes %lu\nticks %lu\nwrites_accepted %lu\n", stats_answers, stats_frames, stats_ticks,
           stats_accepted);
    return 0;
}
#endif
