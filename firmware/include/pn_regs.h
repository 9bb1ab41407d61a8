/* pn_regs.h: lookups, range checks and packed value storage on the generated register tables.
 *
 * A device kind's register values live in one byte array of PN_<KIND>_STORAGE_SIZE bytes, each register
 * at its declared width (little-endian), at the offset the generated table gives. */
#ifndef PN_REGS_H
#define PN_REGS_H

#include "pn_port.h"
#include "pneumo_tables.h"

typedef struct {
    const pn_reg_t *regs;     /* in flash, ascending addresses */
    uint8_t count;
} pn_reg_table_t;

/* The table index of the register at `address`, or -1 if the kind has none there. */
int16_t pn_reg_find(const pn_reg_table_t *table, uint8_t address);
/* Copy entry `index` out of flash. */
void pn_reg_entry(const pn_reg_table_t *table, uint8_t index, pn_reg_t *out);
/* Whether `raw` (the 4 wire bytes) lies in the entry's [minimum, maximum], read with its signedness. */
uint8_t pn_reg_in_range(const pn_reg_t *entry, uint32_t raw);
/* Value of an entry in the storage: sign-extended for signed types, as the 32-bit wire pattern. */
uint32_t pn_store_get(const uint8_t *storage, const pn_reg_t *entry);
void pn_store_set(uint8_t *storage, const pn_reg_t *entry, uint32_t raw);
/* Every register of the table to its default. */
void pn_store_defaults(uint8_t *storage, const pn_reg_table_t *table);
/* The scale of an entry as the exact fraction num / den. */
void pn_reg_scale(const pn_reg_t *entry, uint32_t *num, uint32_t *den);

#endif /* PN_REGS_H */
