/* pn_regs.c: see pn_regs.h. */
#include "pn_regs.h"

void pn_reg_entry(const pn_reg_table_t *table, uint8_t index, pn_reg_t *out)
{
    const pn_reg_t *e = &table->regs[index];
    out->minimum = pn_flash_u32(&e->minimum);
    out->maximum = pn_flash_u32(&e->maximum);
    out->def = pn_flash_u32(&e->def);
    out->offset = pn_flash_u16(&e->offset);
    out->address = pn_flash_u8(&e->address);
    out->type = pn_flash_u8(&e->type);
    out->flags = pn_flash_u8(&e->flags);
    out->scale = pn_flash_u8(&e->scale);
}

int16_t pn_reg_find(const pn_reg_table_t *table, uint8_t address)
{
    uint8_t low = 0;
    uint8_t high = table->count;
    while (low < high) {
        uint8_t mid = (uint8_t)(low + (uint8_t)(high - low) / 2u);
        uint8_t at = pn_flash_u8(&table->regs[mid].address);
        if (at == address) {
            return (int16_t)mid;
        }
        if (at < address) {
            low = (uint8_t)(mid + 1u);
        } else {
            high = mid;
        }
    }
    return -1;
}

/* Two's complement 32-bit pattern to int32_t without implementation-defined conversion. */
static int32_t as_i32(uint32_t raw)
{
    return (raw & 0x80000000u) ? -(int32_t)(~raw) - 1 : (int32_t)raw;
}

uint8_t pn_reg_in_range(const pn_reg_t *entry, uint32_t raw)
{
    if (entry->type == PN_TYPE_U32) {
        return (uint8_t)(raw >= entry->minimum && raw <= entry->maximum);
    }
    return (uint8_t)(as_i32(raw) >= as_i32(entry->minimum) && as_i32(raw) <= as_i32(entry->maximum));
}

static uint8_t width(uint8_t type)
{
    switch (type) {
    case PN_TYPE_U8:
    case PN_TYPE_I8:
        return 1;
    case PN_TYPE_U16:
    case PN_TYPE_I16:
        return 2;
    default:
        return 4;
    }
}

uint32_t pn_store_get(const uint8_t *storage, const pn_reg_t *entry)
{
    const uint8_t *p = storage + entry->offset;
    uint8_t n = width(entry->type);
    uint32_t raw = 0;
    uint8_t i;
    for (i = n; i > 0u; i--) {
        raw = (raw << 8) | p[i - 1u];
    }
    if (n == 1u && entry->type == PN_TYPE_I8 && (raw & 0x80u)) {
        raw |= 0xFFFFFF00u;
    } else if (n == 2u && entry->type == PN_TYPE_I16 && (raw & 0x8000u)) {
        raw |= 0xFFFF0000u;
    }
    return raw;
}

void pn_store_set(uint8_t *storage, const pn_reg_t *entry, uint32_t raw)
{
    uint8_t *p = storage + entry->offset;
    uint8_t n = width(entry->type);
    uint8_t i;
    for (i = 0; i < n; i++) {
        p[i] = (uint8_t)raw;
        raw >>= 8;
    }
}

void pn_store_defaults(uint8_t *storage, const pn_reg_table_t *table)
{
    uint8_t i;
    pn_reg_t entry;
    for (i = 0; i < table->count; i++) {
        pn_reg_entry(table, i, &entry);
        pn_store_set(storage, &entry, entry.def);
    }
}

void pn_reg_scale(const pn_reg_t *entry, uint32_t *num, uint32_t *den)
{
    *num = pn_flash_u32(&pn_scales[entry->scale].num);
    *den = pn_flash_u32(&pn_scales[entry->scale].den);
}
