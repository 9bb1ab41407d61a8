/* pn_host.c: glue for the host build only (the ctypes wrapper in emulator/cfirmware). Never linked into a
 * target image: it lets Python check its mirrors of the C structs and read the generated tables. */
#include "pn_board.h"
#include "pn_bridge.h"
#include "pn_codec.h"
#include "pn_regs.h"

enum {
    PN_HOST_DECODER = 0,
    PN_HOST_EVENT = 1,
    PN_HOST_FRAME = 2,
    PN_HOST_REGVAL = 3,
    PN_HOST_SYNC_ENTRY = 4,
    PN_HOST_SAMPLE = 5,
    PN_HOST_IDENTITY = 6,
    PN_HOST_REG = 7
};

size_t pn_host_sizeof(int which);
uint8_t pn_host_reg_count(uint8_t kind);
int pn_host_reg_entry(uint8_t kind, uint8_t index, pn_reg_t *out);
uint8_t pn_host_wire_signed(uint8_t kind, uint8_t reg);
void pn_host_scale(uint8_t kind, uint8_t index, uint32_t *num, uint32_t *den);
uint16_t pn_host_storage_size(uint8_t kind);

size_t pn_host_sizeof(int which)
{
    switch (which) {
    case PN_HOST_DECODER: return sizeof(pn_decoder_t);
    case PN_HOST_EVENT: return sizeof(pn_event_t);
    case PN_HOST_FRAME: return sizeof(pn_frame_t);
    case PN_HOST_REGVAL: return sizeof(pn_regval_t);
    case PN_HOST_SYNC_ENTRY: return sizeof(pn_sync_entry_t);
    case PN_HOST_SAMPLE: return sizeof(pn_sample_t);
    case PN_HOST_IDENTITY: return sizeof(pn_identity_t);
    case PN_HOST_REG: return sizeof(pn_reg_t);
    default: return 0;
    }
}

static int table_of(uint8_t kind, pn_reg_table_t *table)
{
    switch (kind) {
    case PNEUMO_KIND_BRIDGE: table->regs = pn_brg_regs; table->count = PN_BRG_REG_COUNT; return 1;
    case PNEUMO_KIND_ACTUATOR: table->regs = pn_act_regs; table->count = PN_ACT_REG_COUNT; return 1;
    case PNEUMO_KIND_FIXTURE: table->regs = pn_fix_regs; table->count = PN_FIX_REG_COUNT; return 1;
    default: return 0;
    }
}

uint8_t pn_host_reg_count(uint8_t kind)
{
    pn_reg_table_t table;
    return table_of(kind, &table) ? table.count : 0;
}

uint16_t pn_host_storage_size(uint8_t kind)
{
    switch (kind) {
    case PNEUMO_KIND_BRIDGE: return PN_BRG_STORAGE_SIZE;
    case PNEUMO_KIND_ACTUATOR: return PN_ACT_STORAGE_SIZE;
    case PNEUMO_KIND_FIXTURE: return PN_FIX_STORAGE_SIZE;
    default: return 0;
    }
}

int pn_host_reg_entry(uint8_t kind, uint8_t index, pn_reg_t *out)
{
    pn_reg_table_t table;
    if (!table_of(kind, &table) || index >= table.count) {
        return 0;
    }
    pn_reg_entry(&table, index, out);
    return 1;
}

/* Unknown registers (and unknown kinds) travel signed, as protocol.registers.wire_signed says. */
uint8_t pn_host_wire_signed(uint8_t kind, uint8_t reg)
{
    pn_reg_table_t table;
    pn_reg_t entry;
    int16_t index;
    if (!table_of(kind, &table)) {
        return 1;
    }
    index = pn_reg_find(&table, reg);
    if (index < 0) {
        return 1;
    }
    pn_reg_entry(&table, (uint8_t)index, &entry);
    return (uint8_t)((entry.flags & PN_REG_WIRE_SIGNED) != 0u);
}

void pn_host_scale(uint8_t kind, uint8_t index, uint32_t *num, uint32_t *den)
{
    pn_reg_table_t table;
    pn_reg_t entry;
    *num = 0;
    *den = 0;
    if (table_of(kind, &table) && index < table.count) {
        pn_reg_entry(&table, index, &entry);
        pn_reg_scale(&entry, num, den);
    }
}

/* Decode a whole buffer in C (no per-event call back into Python): events and intact messages seen. */
uint32_t pn_host_decode_all(pn_decoder_t *d, const uint8_t *data, uint32_t len, uint32_t *messages);
uint32_t pn_host_decode_all(pn_decoder_t *d, const uint8_t *data, uint32_t len, uint32_t *messages)
{
    pn_event_t ev;
    uint32_t events = 0;
    uint32_t i;
    *messages = 0;
    for (i = 0; i < len; i++) {
        if (pn_decoder_push(d, data[i], &ev)) {
            events++;
            *messages += ev.kind == PN_FRAME_OK;
        }
    }
    return events;
}

size_t pn_host_board_size(void);
uint32_t pn_host_board_tick_count(const pn_board_t *b);
int64_t pn_host_board_compliance_r7(const pn_board_t *b);

int64_t pn_host_board_compliance_r7(const pn_board_t *b)
{
    return b->compliance_r7;
}

size_t pn_host_board_size(void)
{
    return sizeof(pn_board_t);
}

uint32_t pn_host_board_tick_count(const pn_board_t *b)
{
    return b->tick_count;
}

size_t pn_host_bridge_size(void);
uint32_t pn_host_bridge_tick_count(const pn_bridge_t *b);
uint8_t pn_host_bridge_queue_len(const pn_bridge_t *b);

size_t pn_host_bridge_size(void)
{
    return sizeof(pn_bridge_t);
}

uint32_t pn_host_bridge_tick_count(const pn_bridge_t *b)
{
    return b->tick;
}

uint8_t pn_host_bridge_queue_len(const pn_bridge_t *b)
{
    return b->queue_len;
}
