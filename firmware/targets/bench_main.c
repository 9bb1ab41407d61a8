/* bench_main.c: the measurement image for the microcontroller targets.
 *
 * It links what a board image links (codec, register tables and storage) and times the work of one
 * control period that does not depend on the plant: one full-size request frame decoded byte by byte
 * from the UART, a full-size reply built. The target's pn_target.h maps the markers to something a
 * simulator sees (simavr: GPIOR0 writes). */
#include "pn_codec.h"
#include "pn_regs.h"
#include "pn_target.h"

/* The state a bridge or board keeps, as one object in .bss (measured as static RAM). */
typedef struct {
    pn_decoder_t decoder;
    uint8_t wire_in[PNEUMO_MAX_WIRE_FRAME];
    uint8_t wire_out[PNEUMO_MAX_WIRE_FRAME];
    uint8_t storage[PN_ACT_STORAGE_SIZE];
} bench_state_t;

static bench_state_t state;

int main(void)
{
    pn_regval_t pairs[PNEUMO_MAX_WRITE_REGISTERS];
    pn_reg_table_t table;
    pn_event_t ev;
    uint8_t len;
    uint8_t i;
    uint8_t got = 0;
    table.regs = pn_act_regs;
    table.count = PN_ACT_REG_COUNT;
    pn_store_defaults(state.storage, &table);
    for (i = 0; i < PNEUMO_MAX_WRITE_REGISTERS; i++) {
        pairs[i].reg = (uint8_t)(0x40u + i);
        pairs[i].raw = 0x01020304u * (uint32_t)(i + 1u);
    }
    len = pn_encode_pairs(state.wire_in, 0x10u, PNEUMO_MSG_WRITE_REQUEST, 7u, pairs, PNEUMO_MAX_WRITE_REGISTERS);
    pn_decoder_init(&state.decoder, PN_ACCEPT_REQUESTS);

    PN_MARK_OPEN(0); /* section 0: decode a full frame, check it against the table, build a full reply */
    for (i = 0; i < len && !got; i++) {
        got = pn_decoder_push(&state.decoder, state.wire_in[i], &ev);
    }
    if (got && ev.kind == PN_FRAME_OK) {
        for (i = 0; i < ev.frame.count; i++) {
            pn_regval_t pair;
            pn_reg_t entry;
            int16_t index;
            pn_frame_pair(&ev.frame, i, &pair);
            index = pn_reg_find(&table, pair.reg);
            if (index >= 0) {
                pn_reg_entry(&table, (uint8_t)index, &entry);
                pairs[i].raw = pn_reg_in_range(&entry, pair.raw) ? pair.raw : pn_store_get(state.storage, &entry);
            }
            pairs[i].reg = pair.reg;
        }
        len = pn_encode_pairs(state.wire_out, ev.frame.address, PNEUMO_MSG_READ_REPLY, ev.frame.seq, pairs,
                              ev.frame.count);
    } else {
        len = 0;
    }
    PN_MARK_CLOSE(0);
    PN_REPORT(len);
    PN_REPORT(got ? ev.kind : 0xFFu);
    PN_HALT();
    return 0;
}
