/* pn_nv_host.c: the host build's non-volatile memory is a buffer of PN_NV_IMAGE_SIZE bytes the caller owns
 * (the emulator: emulator/cfirmware/board.py); these move bytes between it and the core as a target's main
 * loop moves them between its EEPROM and the core (pn_nvstore.h). */
#include "pn_nvstore.h"

uint16_t pn_host_nv_size(void);
void pn_host_nv_load(pn_board_t *b, const uint8_t *memory);
uint8_t pn_host_nv_service(pn_board_t *b, uint8_t *memory);

uint16_t pn_host_nv_size(void)
{
    return PN_NV_IMAGE_SIZE;
}

/* A load from `memory`, as at every reset and power-up and for RESTORE. */
void pn_host_nv_load(pn_board_t *b, const uint8_t *memory)
{
    pn_nv_reader_t check;
    pn_nv_reader_t apply;
    uint16_t at;
    pn_nv_reader_start(&check, 0);
    for (at = 0; at < PN_NV_IMAGE_SIZE; at++) {
        pn_nv_reader_byte(&check, b, memory[at]);
    }
    if (pn_nv_reader_status(&check) != PNEUMO_NV_STATUS_LOADED) {
        pn_nv_loaded(b, &check, NULL);
        return;
    }
    pn_nv_reader_start(&apply, 1);
    for (at = 0; at < PN_NV_IMAGE_SIZE; at++) {
        pn_nv_reader_byte(&apply, b, memory[at]);
    }
    pn_nv_loaded(b, &check, &apply);
}

/* Carry out the board's NV_COMMAND request on `memory`; returns 1 when the memory was written. */
uint8_t pn_host_nv_service(pn_board_t *b, uint8_t *memory)
{
    pn_nv_writer_t writer;
    uint16_t at;
    switch (pn_board_nv_request(b)) {
    case PNEUMO_NV_SAVE:
        pn_nv_writer_start(&writer, b);
        for (at = 0; at < PN_NV_IMAGE_SIZE; at++) {
            memory[at] = pn_nv_writer_byte(&writer, b);
        }
        pn_nv_saved(b);
        return 1;
    case PNEUMO_NV_ERASE:
        for (at = 0; at < PN_NV_IMAGE_SIZE; at++) {
            memory[at] = PN_NV_ERASED;
        }
        pn_nv_erased(b);
        return 1;
    case PNEUMO_NV_RESTORE:
        pn_host_nv_load(b, memory);
        return 0;
    default:
        return 0;
    }
}
