/* pn_nvstore.h: the board's non-volatile store, as the portable core sees it (protocol/nvstore.py).
 *
 * The registers flagged PN_REG_PERSISTENT (calibration, gain banks, control law, limits) are kept in an
 * image of PN_NV_IMAGE_SIZE bytes: magic, layout id, saves count, their values at their widths, CRC-16.
 * The core never touches the memory that holds it (EEPROM, flash, a host buffer): it computes the bytes a
 * SAVE writes and takes the bytes a load reads, one at a time, so a target moves them between its memory
 * and the core in its main loop, with no image copy in RAM and no indirect call.
 *
 * A host write of NV_COMMAND leaves a request (pn_board_nv_request); the target carries it out before the
 * next frame or tick:
 *   SAVE:    pn_nv_writer_start(&w, b); for at in 0 .. PN_NV_IMAGE_SIZE - 1: memory[at] =
 *            pn_nv_writer_byte(&w, b); then pn_nv_saved(b)
 *   ERASE:   every memory byte to PN_NV_ERASED; then pn_nv_erased(b)
 *   RESTORE: a load, as at every reset and power-up (after pn_board_init or pn_board_reset and the build's
 *            defaults): pn_nv_reader_start(&r, 0); feed every byte; if pn_nv_reader_status(&r) ==
 *            PNEUMO_NV_STATUS_LOADED: pn_nv_reader_start(&r2, 1) and feed every byte again (this pass
 *            stores the values); then pn_nv_loaded(b, &r, &r2) (without a second pass: pn_nv_loaded(b,
 *            &r, NULL)). An image with a bad magic, layout, CRC or a value out of range is refused whole;
 *            an erased memory is blank. */
#ifndef PN_NVSTORE_H
#define PN_NVSTORE_H

#include "pn_board.h"

/* Walks the image byte by byte: the header, each persistent register (its table entry read from flash
 * once), the CRC. */
typedef struct {
    pn_reg_t entry;    /* the register the walk is in */
    uint32_t saves;    /* the image's saves count */
    uint32_t value;    /* the register being read, once its bytes are in */
    uint16_t at;       /* bytes passed so far */
    uint16_t crc;      /* CRC register over the bytes before the image's CRC */
    uint16_t stored;   /* the image's own CRC (reader) */
    uint8_t index;     /* table index of the register the walk is in (PN_ACT_REG_COUNT: past the last) */
    uint8_t got;       /* its bytes passed so far */
    uint8_t bytes[4];  /* reader: its bytes read so far */
    uint8_t erased;    /* reader: every byte so far read PN_NV_ERASED */
    uint8_t bad;       /* reader: a bad magic or layout id, or a value out of range */
    uint8_t apply;     /* reader: store the values (second pass) */
    uint8_t touched;   /* reader, second pass: the gain banks whose values changed (1 position, 2 force,
                        * 4 compliance), so that only those are decoded again */
} pn_nv_walk_t;

typedef pn_nv_walk_t pn_nv_reader_t;
typedef pn_nv_walk_t pn_nv_writer_t;

/* What NV_COMMAND asked for and the target has not yet carried out (PNEUMO_NV_*, 0: nothing). */
uint8_t pn_board_nv_request(const pn_board_t *b);

/* The bytes of the image a SAVE writes now (the persistent registers' values, NV_SAVES + 1), in order:
 * pn_nv_writer_start, then PN_NV_IMAGE_SIZE calls of pn_nv_writer_byte. */
void pn_nv_writer_start(pn_nv_writer_t *w, const pn_board_t *b);
uint8_t pn_nv_writer_byte(pn_nv_writer_t *w, const pn_board_t *b);
/* The target wrote the whole image: NV_SAVES + 1, NV_STATUS LOADED, the request done. */
void pn_nv_saved(pn_board_t *b);
/* The target erased the memory: NV_SAVES 0, NV_STATUS BLANK, the request done (the registers keep their
 * values until the next reset, which then leaves the build's defaults). */
void pn_nv_erased(pn_board_t *b);
/* The memory refused the write: the request done, NV_SAVES and NV_STATUS as they were (a host that checks
 * its save sees it did not take). */
void pn_nv_not_written(pn_board_t *b);

void pn_nv_reader_start(pn_nv_reader_t *r, uint8_t apply);
/* The next byte of the memory (PN_NV_IMAGE_SIZE of them, in order); with apply, values go to `b`. */
void pn_nv_reader_byte(pn_nv_reader_t *r, pn_board_t *b, uint8_t byte);
/* After every byte: PNEUMO_NV_STATUS_BLANK, _LOADED (a valid image) or _REFUSED. */
uint8_t pn_nv_reader_status(const pn_nv_reader_t *r);
/* The load is over (`check` the checking pass, `applied` the storing pass or NULL when there was none):
 * NV_STATUS and NV_SAVES set, the settings and the gain banks that changed decoded again, the request
 * done. */
void pn_nv_loaded(pn_board_t *b, const pn_nv_reader_t *check, const pn_nv_reader_t *applied);

#endif /* PN_NVSTORE_H */
