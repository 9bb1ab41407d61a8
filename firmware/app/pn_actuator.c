/* pn_actuator.c: an actuator board's main loop on its HAL (see pn_actuator.h); linked where a HAL exists. */
#include "pn_actuator.h"

#include "pn_nvstore.h"

#ifndef PN_FIRMWARE_TARGET
#define PN_FIRMWARE_TARGET PNEUMO_TARGET_UNKNOWN /* a target's Makefile names itself (-DPN_FIRMWARE_TARGET=) */
#endif
#ifndef PN_FIRMWARE_BUILD
#define PN_FIRMWARE_BUILD 0u /* the build's hash, when the build states one (-DPN_FIRMWARE_BUILD=) */
#endif

#define NV_IMAGE_AT 0u /* the store's image at the start of the memory; the identity block is at its end */

PN_STATIC_ASSERT(PN_HAL_I2C_ANSWER_BYTES == PN_I2C_ANSWER_BUFFER, hal_answer_buffer_holds_an_answer);

int16_t pn_actuator_period(pn_board_t *board, pn_hal_t *hal)
{
    int16_t duty = fw_tick(board, hal_encoder_read(hal), hal_adc_read(hal));
    hal_pwm_set(hal, duty);
    return duty;
}

uint8_t pn_actuator_identity(pn_hal_t *hal, uint8_t fallback_address, pn_board_identity_t *identity)
{
    uint8_t block[PN_IDENTITY_BYTES];
    uint16_t sum = 0;
    uint16_t check;
    uint8_t i;
    identity->firmware_major = PN_FW_FIRMWARE_MAJOR;
    identity->firmware_minor = PN_FW_FIRMWARE_MINOR;
    identity->firmware_patch = PN_FW_FIRMWARE_PATCH;
    identity->board_id = fallback_address;
    identity->capabilities = (uint16_t)(PN_FW_BOARD_CAPABILITIES & ~PNEUMO_CAP_SIMULATED);
    identity->target = (uint8_t)PN_FIRMWARE_TARGET;
    identity->build = (uint32_t)PN_FIRMWARE_BUILD;
    if (hal_nv_read(hal, (uint16_t)(hal_nv_size(hal) - PN_IDENTITY_BYTES), block, PN_IDENTITY_BYTES) != PN_NV_OK) {
        return fallback_address;
    }
    for (i = 0; i < PN_IDENTITY_BYTES - 2u; i++) {
        sum = (uint16_t)(sum + block[i]);
    }
    check = (uint16_t)(block[8] | (uint16_t)block[9] << 8);
    sum = (uint16_t)~sum;
    if (sum != check || block[6] < PNEUMO_ACTUATOR_ADDRESS_MIN || block[6] > PNEUMO_ACTUATOR_ADDRESS_MAX) {
        return fallback_address; /* erased, or never written */
    }
    identity->board_id = (uint32_t)block[0] | (uint32_t)block[1] << 8 | (uint32_t)block[2] << 16 |
                         (uint32_t)block[3] << 24;
    identity->capabilities = (uint16_t)(block[4] | (uint16_t)block[5] << 8);
    return block[6];
}

/* One byte of the store's image from the memory (an unreadable one reads as erased). */
static uint8_t nv_byte(pn_hal_t *hal, uint16_t at)
{
    uint8_t byte = PN_NV_ERASED;
    if (hal_nv_read(hal, (uint16_t)(NV_IMAGE_AT + at), &byte, 1u) != PN_NV_OK) {
        byte = PN_NV_ERASED;
    }
    return byte;
}

/* A pass over the store: every byte checked, and with `apply` a valid image's values stored as they come
 * (only when the image is known valid: the memory changes only through this board's own writes, and a
 * power-up checks it first). */
static void nv_pass(pn_board_t *b, pn_hal_t *hal, pn_nv_reader_t *r, uint8_t apply)
{
    uint16_t at;
    pn_nv_reader_start(r, apply);
    for (at = 0; at < PN_NV_IMAGE_SIZE; at++) {
        pn_nv_reader_byte(r, b, nv_byte(hal, at));
    }
}

/* The store loaded into the board's persistent registers (pn_nvstore.h): checked whole, then, valid,
 * stored in one more pass; `known_valid` skips the check. Returns whether the memory holds a valid image. */
static uint8_t nv_load(pn_board_t *b, pn_hal_t *hal, uint8_t known_valid)
{
    pn_nv_reader_t check;
    pn_nv_reader_t apply;
    if (!known_valid) {
        nv_pass(b, hal, &check, 0);
        if (pn_nv_reader_status(&check) != PNEUMO_NV_STATUS_LOADED) {
            pn_nv_loaded(b, &check, NULL);
            return 0;
        }
    }
    nv_pass(b, hal, &apply, 1);
    pn_nv_loaded(b, &apply, &apply);
    return (uint8_t)(pn_nv_reader_status(&apply) == PNEUMO_NV_STATUS_LOADED);
}

/* One step of a SAVE or ERASE in progress, at most one per control period (an EEPROM byte takes 3.4 ms:
 * the main loop goes on taking the bus's transactions and sleeping in between): the image's next bytes
 * compared with the memory, and the first that differs written; the end of the image finishes it. A write
 * the memory refuses ends it unfinished: NV_SAVES stays as it was, which the host's check of the save
 * reads. */
static void nv_step(pn_actuator_t *a, pn_hal_t *hal)
{
    pn_board_t *b = &a->board;
    uint8_t erase = (uint8_t)(a->nv_busy == PNEUMO_NV_ERASE);
    if (b->tick_count == a->nv_tick) {
        return;
    }
    a->nv_tick = b->tick_count;
    while (a->nv.at < PN_NV_IMAGE_SIZE) {
        uint16_t at = a->nv.at;
        uint8_t byte = pn_nv_writer_byte(&a->nv, b);
        if (erase) {
            byte = PN_NV_ERASED;
        }
        if (nv_byte(hal, at) != byte) {
            if (hal_nv_write(hal, (uint16_t)(NV_IMAGE_AT + at), &byte, 1u) != PN_NV_OK) {
                pn_nv_not_written(b);
                a->nv_busy = 0;
                a->nv_valid = 0;
            }
            return;
        }
    }
    if (erase) {
        pn_nv_erased(b);
    } else {
        pn_nv_saved(b);
    }
    a->nv_valid = (uint8_t)!erase;
    a->nv_busy = 0;
}

/* What NV_COMMAND asked for: a load now (one pass: the image is known valid, or a check), a SAVE or ERASE
 * started (nv_step carries it out, one changed byte per period). One at a time: a request made while a
 * SAVE or ERASE runs waits for it. */
static void nv_service(pn_actuator_t *a, pn_hal_t *hal)
{
    uint8_t request = pn_board_nv_request(&a->board);
    if (a->nv_busy) {
        return;
    }
    if (request == PNEUMO_NV_RESTORE) {
        a->nv_valid = nv_load(&a->board, hal, a->nv_valid);
    } else if (request == PNEUMO_NV_SAVE || request == PNEUMO_NV_ERASE) {
        a->nv_busy = request;
        a->nv_tick = (uint32_t)(a->board.tick_count - 1u); /* the first byte at once */
        pn_nv_writer_start(&a->nv, &a->board);
    }
}

void pn_actuator_start(pn_actuator_t *a, pn_hal_t *hal, uint8_t address, const pn_board_identity_t *identity)
{
    pn_board_init(&a->board, address, identity);
    a->nv_busy = 0;
    a->nv_valid = nv_load(&a->board, hal, 0); /* power-up: the saved configuration, else the defaults */
    pn_board_observe(&a->board, hal_encoder_read(hal), hal_adc_read(hal));
}

void pn_actuator_service(pn_actuator_t *a, pn_hal_t *hal)
{
    const pn_i2c_write_t *w;
    while ((w = hal_i2c_slave_take(hal)) != NULL) {
        if (w->general_call) {
            if (pn_board_i2c_general_call(&a->board, w->data, w->len)) {
                (void)pn_actuator_period(&a->board, hal);
            }
        } else {
            uint8_t *answer = hal_i2c_slave_answer_begin(hal);
            hal_i2c_slave_answer_end(hal, pn_board_i2c_transfer(&a->board, w->data, w->len, answer));
            if (pn_board_nv_request(&a->board)) {
                nv_service(a, hal); /* after the answer: the master is not kept waiting */
            }
        }
    }
    if (a->nv_busy) {
        nv_step(a, hal);
    } else if (pn_board_nv_request(&a->board)) {
        nv_service(a, hal); /* a request that waited for the one before */
    }
}
