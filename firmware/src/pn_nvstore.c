/* pn_nvstore.c: see pn_nvstore.h; the image is protocol/nvstore.py's, byte for byte. */
#include "pn_nvstore.h"

#include "pn_regs.h"

static const pn_reg_table_t nv_table = {pn_act_regs, PN_ACT_REG_COUNT};

#define VALUES_END (PN_NV_HEADER_SIZE + PN_NV_VALUES_SIZE)

static uint16_t crc_byte(uint16_t crc, uint8_t byte)
{
    uint8_t bit;
    crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)byte << 8));
    for (bit = 0; bit < 8u; bit++) {
        crc = (crc & 0x8000u) ? (uint16_t)((uint16_t)(crc << 1) ^ PNEUMO_CRC_POLY) : (uint16_t)(crc << 1);
    }
    return crc;
}

static uint8_t width_of(uint8_t type)
{
    if (type == PN_TYPE_U8 || type == PN_TYPE_I8) {
        return 1u;
    }
    return (type == PN_TYPE_U16 || type == PN_TYPE_I16) ? 2u : 4u;
}

/* The table index of the first persistent register at or after `index` (PN_ACT_REG_COUNT: none); only
 * each entry's flags byte is read from flash. */
static uint8_t next_persistent(uint8_t index)
{
    while (index < PN_ACT_REG_COUNT && !(pn_flash_u8(&pn_act_regs[index].flags) & PN_REG_PERSISTENT)) {
        index++;
    }
    return index;
}

static uint32_t reg_value(const pn_board_t *b, uint8_t index)
{
    pn_reg_t entry;
    pn_reg_entry(&nv_table, index, &entry);
    return pn_store_get(b->storage, &entry);
}

static void reg_store(pn_board_t *b, uint8_t index, uint32_t raw)
{
    pn_reg_t entry;
    pn_reg_entry(&nv_table, index, &entry);
    pn_store_set(b->storage, &entry, raw);
}

uint8_t pn_board_nv_request(const pn_board_t *b)
{
    return b->nv_request;
}

/* The gain bank a register belongs to, as pn_board_reload_banks's mask (0: none). */
static uint8_t bank_bit(uint8_t address)
{
    if (address >= PN_ACT_POSITION_A1 && address <= PN_ACT_POSITION_N) {
        return 1u;
    }
    if (address >= PN_ACT_FORCE_A1 && address <= PN_ACT_FORCE_N) {
        return 2u;
    }
    if (address >= PN_ACT_COMPLIANCE_A1 && address <= PN_ACT_COMPLIANCE_N) {
        return 4u;
    }
    return 0u;
}

/* The walk into the next persistent register at or after `index` (its entry read once). */
static void walk_to(pn_nv_walk_t *w, uint8_t index)
{
    w->index = next_persistent(index);
    w->got = 0;
    w->value = 0;
    if (w->index < PN_ACT_REG_COUNT) {
        pn_reg_entry(&nv_table, w->index, &w->entry);
    }
}

static void walk_start(pn_nv_walk_t *w)
{
    w->saves = 0;
    w->at = 0;
    w->crc = PNEUMO_CRC_INIT;
    w->stored = 0;
    w->erased = 1;
    w->bad = 0;
    w->apply = 0;
    w->touched = 0;
    walk_to(w, 0);
}

void pn_nv_writer_start(pn_nv_writer_t *w, const pn_board_t *b)
{
    walk_start(w);
    w->saves = reg_value(b, PN_ACT_I_NV_SAVES) + 1u;
}

uint8_t pn_nv_writer_byte(pn_nv_writer_t *w, const pn_board_t *b)
{
    uint16_t at = w->at;
    uint8_t byte;
    if (at >= PN_NV_IMAGE_SIZE) {
        return PN_NV_ERASED;
    }
    w->at++;
    if (at >= VALUES_END) {
        uint16_t crc = (uint16_t)(w->crc ^ (uint16_t)PNEUMO_CRC_XOROUT);
        return at == VALUES_END ? (uint8_t)(crc & 0xFFu) : (uint8_t)(crc >> 8);
    }
    if (at == 0u) {
        byte = PN_NV_MAGIC0;
    } else if (at == 1u) {
        byte = PN_NV_MAGIC1;
    } else if (at == 2u) {
        byte = (uint8_t)(PN_NV_LAYOUT_ID & 0xFFu);
    } else if (at == 3u) {
        byte = (uint8_t)(PN_NV_LAYOUT_ID >> 8);
    } else if (at < PN_NV_HEADER_SIZE) {
        byte = (uint8_t)(w->saves >> (8u * (at - 4u)));
    } else {
        byte = w->index < PN_ACT_REG_COUNT ? b->storage[w->entry.offset + w->got] : PN_NV_ERASED;
        w->got++;
        if (w->index < PN_ACT_REG_COUNT && w->got == width_of(w->entry.type)) {
            walk_to(w, (uint8_t)(w->index + 1u));
        }
    }
    w->crc = crc_byte(w->crc, byte);
    return byte;
}

void pn_nv_saved(pn_board_t *b)
{
    reg_store(b, PN_ACT_I_NV_SAVES, reg_value(b, PN_ACT_I_NV_SAVES) + 1u);
    reg_store(b, PN_ACT_I_NV_STATUS, PNEUMO_NV_STATUS_LOADED);
    b->nv_request = 0;
}

void pn_nv_erased(pn_board_t *b)
{
    reg_store(b, PN_ACT_I_NV_SAVES, 0);
    reg_store(b, PN_ACT_I_NV_STATUS, PNEUMO_NV_STATUS_BLANK);
    b->nv_request = 0;
}

void pn_nv_not_written(pn_board_t *b)
{
    b->nv_request = 0;
}

void pn_nv_reader_start(pn_nv_reader_t *r, uint8_t apply)
{
    walk_start(r);
    r->apply = apply;
}

/* One byte of the register being read; a whole value is range checked, then the next register is due. */
static void take_value(pn_nv_reader_t *r, pn_board_t *b, uint8_t byte)
{
    uint8_t width;
    if (r->index >= PN_ACT_REG_COUNT) {
        r->bad = 1;
        return;
    }
    width = width_of(r->entry.type);
    r->bytes[r->got] = byte;
    if (r->apply && b->storage[r->entry.offset + r->got] != byte) {
        b->storage[r->entry.offset + r->got] = byte;
        r->touched = (uint8_t)(r->touched | bank_bit(r->entry.address));
    }
    r->got++;
    if (r->got < width) {
        return;
    }
    r->value = (uint32_t)r->bytes[0];
    if (width > 1u) {
        r->value |= (uint32_t)r->bytes[1] << 8;
    }
    if (width > 2u) {
        r->value |= (uint32_t)r->bytes[2] << 16 | (uint32_t)r->bytes[3] << 24;
    }
    if (width == 1u && r->entry.type == PN_TYPE_I8 && (r->value & 0x80u)) {
        r->value |= 0xFFFFFF00u;
    } else if (width == 2u && r->entry.type == PN_TYPE_I16 && (r->value & 0x8000u)) {
        r->value |= 0xFFFF0000u;
    }
    if (!pn_reg_in_range(&r->entry, r->value)) {
        r->bad = 1;
    }
    walk_to(r, (uint8_t)(r->index + 1u));
}

void pn_nv_reader_byte(pn_nv_reader_t *r, pn_board_t *b, uint8_t byte)
{
    uint16_t at = r->at;
    if (at >= PN_NV_IMAGE_SIZE) {
        return;
    }
    r->at++;
    if (byte != PN_NV_ERASED) {
        r->erased = 0;
    }
    if (at >= VALUES_END) {
        r->stored = (uint16_t)(r->stored | (uint16_t)byte << (8u * (at - VALUES_END)));
        return;
    }
    r->crc = crc_byte(r->crc, byte);
    if (at == 0u) {
        r->bad = (uint8_t)(r->bad | (byte != PN_NV_MAGIC0));
    } else if (at == 1u) {
        r->bad = (uint8_t)(r->bad | (byte != PN_NV_MAGIC1));
    } else if (at == 2u) {
        r->bad = (uint8_t)(r->bad | (byte != (PN_NV_LAYOUT_ID & 0xFFu)));
    } else if (at == 3u) {
        r->bad = (uint8_t)(r->bad | (byte != (PN_NV_LAYOUT_ID >> 8)));
    } else if (at < PN_NV_HEADER_SIZE) {
        r->saves |= (uint32_t)byte << (8u * (at - 4u));
    } else {
        take_value(r, b, byte);
    }
}

uint8_t pn_nv_reader_status(const pn_nv_reader_t *r)
{
    uint16_t crc = (uint16_t)(r->crc ^ (uint16_t)PNEUMO_CRC_XOROUT);
    if (r->erased) {
        return PNEUMO_NV_STATUS_BLANK;
    }
    if (r->at < PN_NV_IMAGE_SIZE || r->bad || crc != r->stored) {
        return PNEUMO_NV_STATUS_REFUSED;
    }
    return PNEUMO_NV_STATUS_LOADED;
}

void pn_nv_loaded(pn_board_t *b, const pn_nv_reader_t *check, const pn_nv_reader_t *applied)
{
    uint8_t status = pn_nv_reader_status(check);
    reg_store(b, PN_ACT_I_NV_STATUS, status);
    reg_store(b, PN_ACT_I_NV_SAVES, status == PNEUMO_NV_STATUS_LOADED ? check->saves : 0u);
    if (applied != NULL) {
        pn_board_reload_banks(b, applied->touched);
    }
    b->nv_request = 0;
}
