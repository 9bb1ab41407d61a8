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

/* The table index of the first persistent register at or after `index` (PN_ACT_REG_COUNT: none). */
static uint8_t next_persistent(uint8_t index)
{
    pn_reg_t entry;
    while (index < PN_ACT_REG_COUNT) {
        pn_reg_entry(&nv_table, index, &entry);
        if (entry.flags & PN_REG_PERSISTENT) {
            break;
        }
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

/* Byte `offset` of the values part: the register it falls in, at its storage width (little-endian). */
static uint8_t value_byte(const pn_board_t *b, uint16_t offset)
{
    uint8_t index = next_persistent(0);
    pn_reg_t entry;
    while (index < PN_ACT_REG_COUNT) {
        uint8_t width;
        pn_reg_entry(&nv_table, index, &entry);
        width = width_of(entry.type);
        if (offset < width) {
            return b->storage[entry.offset + offset];
        }
        offset = (uint16_t)(offset - width);
        index = next_persistent((uint8_t)(index + 1u));
    }
    return PN_NV_ERASED;
}

static uint8_t header_byte(const pn_board_t *b, uint16_t at)
{
    uint32_t saves = reg_value(b, PN_ACT_I_NV_SAVES) + 1u;
    switch (at) {
    case 0: return PN_NV_MAGIC0;
    case 1: return PN_NV_MAGIC1;
    case 2: return (uint8_t)(PN_NV_LAYOUT_ID & 0xFFu);
    case 3: return (uint8_t)(PN_NV_LAYOUT_ID >> 8);
    default: return (uint8_t)(saves >> (8u * (at - 4u)));
    }
}

uint8_t pn_nv_image_byte(const pn_board_t *b, uint16_t at)
{
    uint16_t crc = PNEUMO_CRC_INIT;
    uint16_t i;
    if (at < PN_NV_HEADER_SIZE) {
        return header_byte(b, at);
    }
    if (at < VALUES_END) {
        return value_byte(b, (uint16_t)(at - PN_NV_HEADER_SIZE));
    }
    for (i = 0; i < PN_NV_HEADER_SIZE; i++) {
        crc = crc_byte(crc, header_byte(b, i));
    }
    for (i = 0; i < PN_NV_VALUES_SIZE; i++) {
        crc = crc_byte(crc, value_byte(b, i));
    }
    crc = (uint16_t)(crc ^ PNEUMO_CRC_XOROUT);
    return at == VALUES_END ? (uint8_t)(crc & 0xFFu) : (uint8_t)(crc >> 8);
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

void pn_nv_reader_start(pn_nv_reader_t *r, uint8_t apply)
{
    r->saves = 0;
    r->value = 0;
    r->at = 0;
    r->crc = PNEUMO_CRC_INIT;
    r->stored = 0;
    r->index = next_persistent(0);
    r->got = 0;
    r->erased = 1;
    r->bad = 0;
    r->apply = apply;
}

/* One byte of the register being read; a whole value is range checked, then the next register is due. */
static void take_value(pn_nv_reader_t *r, pn_board_t *b, uint8_t byte)
{
    pn_reg_t entry;
    uint8_t width;
    if (r->index >= PN_ACT_REG_COUNT) {
        r->bad = 1;
        return;
    }
    pn_reg_entry(&nv_table, r->index, &entry);
    width = width_of(entry.type);
    r->value |= (uint32_t)byte << (8u * r->got);
    if (r->apply) {
        b->storage[entry.offset + r->got] = byte;
    }
    r->got++;
    if (r->got < width) {
        return;
    }
    if (width == 1u && entry.type == PN_TYPE_I8 && (r->value & 0x80u)) {
        r->value |= 0xFFFFFF00u;
    } else if (width == 2u && entry.type == PN_TYPE_I16 && (r->value & 0x8000u)) {
        r->value |= 0xFFFF0000u;
    }
    if (!pn_reg_in_range(&entry, r->value)) {
        r->bad = 1;
    }
    r->value = 0;
    r->got = 0;
    r->index = next_persistent((uint8_t)(r->index + 1u));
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

void pn_nv_loaded(pn_board_t *b, const pn_nv_reader_t *r)
{
    uint8_t status = pn_nv_reader_status(r);
    reg_store(b, PN_ACT_I_NV_STATUS, status);
    reg_store(b, PN_ACT_I_NV_SAVES, status == PNEUMO_NV_STATUS_LOADED ? r->saves : 0u);
    pn_board_reload(b);
    b->nv_request = 0;
}
