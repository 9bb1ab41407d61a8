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
 *   SAVE:    for at in 0 .. PN_NV_IMAGE_SIZE - 1: memory[at] = pn_nv_image_byte(b, at); then pn_nv_saved(b)
 *   ERASE:   every memory byte to PN_NV_ERASED; then pn_nv_erased(b)
 *   RESTORE: a load, as at every reset and power-up (after pn_board_init or pn_board_reset and the build's
 *            defaults): pn_nv_reader_start(&r, 0); feed every byte; if pn_nv_reader_status(&r) ==
 *            PNEUMO_NV_STATUS_LOADED: pn_nv_reader_start(&r2, 1) and feed every byte again (this pass
 *            stores the values); then pn_nv_loaded(b, &r). An image with a bad magic, layout, CRC or a
 *            value out of range is refused whole; an erased memory is blank. */
#ifndef PN_NVSTORE_H
#define PN_NVSTORE_H

#include "pn_board.h"

typedef struct {
    uint32_t saves;    /* the image's saves count */
    uint32_t value;    /* the register being read */
    uint16_t at;       /* bytes taken so far */
    uint16_t crc;      /* CRC register over the bytes before the image's CRC */
    uint16_t stored;   /* the image's own CRC */
    uint8_t index;     /* table index of the register being read */
    uint8_t got;       /* its bytes read so far */
    uint8_t erased;    /* every byte so far read PN_NV_ERASED */
    uint8_t bad;       /* a bad magic or layout id, or a value out of range */
    uint8_t apply;     /* store the values (second pass) */
} pn_nv_reader_t;

/* What NV_COMMAND asked for and the target has not yet carried out (PNEUMO_NV_*, 0: nothing). */
uint8_t pn_board_nv_request(const pn_board_t *b);

/* Byte `at` of the image a SAVE writes now: the persistent registers' values, NV_SAVES + 1. */
uint8_t pn_nv_image_byte(const pn_board_t *b, uint16_t at);
/* The target wrote the whole image: NV_SAVES + 1, NV_STATUS LOADED, the request done. */
void pn_nv_saved(pn_board_t *b);
/* The target erased the memory: NV_SAVES 0, NV_STATUS BLANK, the request done (the registers keep their
 * values until the next reset, which then leaves the build's defaults). */
void pn_nv_erased(pn_board_t *b);

void pn_nv_reader_start(pn_nv_reader_t *r, uint8_t apply);
/* The next byte of the memory (PN_NV_IMAGE_SIZE of them, in order); with apply, values go to `b`. */
void pn_nv_reader_byte(pn_nv_reader_t *r, pn_board_t *b, uint8_t byte);
/* After every byte: PNEUMO_NV_STATUS_BLANK, _LOADED (a valid image) or _REFUSED. */
uint8_t pn_nv_reader_status(const pn_nv_reader_t *r);
/* The load is over (`r` the checking pass): NV_STATUS and NV_SAVES set, settings decoded from the
 * registers, the request done. */
void pn_nv_loaded(pn_board_t *b, const pn_nv_reader_t *r);

#endif /* PN_NVSTORE_H */
