/* tick_main.c: the actuator board image for the budgets: one full request frame handled, and the control
 * tick in every closed-loop mode and both laws (the most expensive paths), each timed on its own.
 *
 * Section 0: one full-size WriteRequest (11 registers) decoded from the UART byte by byte, checked and
 * applied by the board, and its reply built. Section 1: one fw_tick (each tick is a section; the harness
 * reports every one and the worst is the budget). */
#include "pn_board.h"
#include "pn_codec.h"
#include "pn_target.h"

typedef struct {
    pn_board_t board;
    pn_decoder_t decoder;
    uint8_t wire_in[PNEUMO_MAX_WIRE_FRAME];
    uint8_t wire_out[PNEUMO_MAX_WIRE_FRAME];
} image_state_t;

static image_state_t state;

static void write2(uint8_t r1, uint32_t v1, uint8_t r2, uint32_t v2)
{
    pn_regval_t pairs[2];
    uint8_t reg;
    pairs[0].reg = r1;
    pairs[0].raw = v1;
    pairs[1].reg = r2;
    pairs[1].raw = v2;
    (void)pn_board_write(&state.board, pairs, 2, &reg);
}

static void run_ticks(uint8_t n, int32_t *counts)
{
    uint8_t i;
    for (i = 0; i < n; i++) {
        int16_t adc = (int16_t)(100 + (i & 7));
        PN_MARK_OPEN(1);
        (void)fw_tick(&state.board, *counts, adc);
        PN_MARK_CLOSE(1);
        *counts += (i & 1u) ? 3 : -2;
        pn_board_feed_watchdog(&state.board);
    }
}

int main(void)
{
    static const pn_board_identity_t identity = {0x50450010u, 0x011Fu, 1, 0, 0, 0, 0};
    pn_regval_t pairs[PNEUMO_MAX_WRITE_REGISTERS];
    pn_event_t ev;
    int32_t counts = 10000;
    uint8_t len;
    uint8_t i;
    uint8_t got = 0;
    pn_board_init(&state.board, 0x10u, &identity);
    pn_board_observe(&state.board, counts, 100);
    /* the gain bank rows (idle-only writes) with their own defaults: a full, valid, accepted write */
    for (i = 0; i < PNEUMO_MAX_WRITE_REGISTERS; i++) {
        pairs[i].reg = (uint8_t)(PN_ACT_FORCE_A1 + i);
        pairs[i].raw = pn_board_read(&state.board, pairs[i].reg);
    }
    len = pn_encode_pairs(state.wire_in, 0x10u, PNEUMO_MSG_WRITE_REQUEST, 3u, pairs, PNEUMO_MAX_WRITE_REGISTERS);
    pn_decoder_init(&state.decoder, PN_ACCEPT_REQUESTS);

    PN_MARK_OPEN(0);
    for (i = 0; i < len && !got; i++) {
        got = pn_decoder_push(&state.decoder, state.wire_in[i], &ev);
    }
    len = (got && ev.kind == PN_FRAME_OK) ? pn_board_handle(&state.board, &ev.frame, state.wire_out) : 0u;
    PN_MARK_CLOSE(0);
    PN_REPORT(len);

    write2(PN_ACT_PWM_DEADZONE, 30, PN_ACT_FORCE_PWM_DITHER, 1);
    for (i = 0; i < 2u; i++) {
        write2(PN_ACT_MODE, PNEUMO_MODE_IDLE, PN_ACT_CONTROL_LAW, i ? PNEUMO_LAW_PAPER : PNEUMO_LAW_OFFSET_FREE);
        write2(PN_ACT_POSITION_SETPOINT, 12000, PN_ACT_MODE, PNEUMO_MODE_POSITION);
        run_ticks(20, &counts);
        write2(PN_ACT_FORCE_SETPOINT, 3000, PN_ACT_MODE, PNEUMO_MODE_FORCE);
        run_ticks(20, &counts);
        write2(PN_ACT_POSITION_SETPOINT, 10000, PN_ACT_MODE, PNEUMO_MODE_COMPLIANCE);
        run_ticks(20, &counts);
    }
    PN_REPORT(state.board.mode);
    PN_HALT();
    return 0;
}
