/* layout.c: where the emulator finds an actuator board's live state in the RAM of a target image, as that
 * target's compiler lays out the structs (int64 fields are byte-aligned on the AVR, 8-byte on the host).
 * Never linked: emulator/cfirmware/images.py compiles it for the target and reads each offset back as the
 * size of an array (minus one) with nm. */
#include <stddef.h>

#include "pn_actuator.h"

#define LAYOUT(name, offset) char pn_layout_##name[(offset) + 1];

LAYOUT(board, offsetof(pn_actuator_t, board))
LAYOUT(mode, offsetof(pn_board_t, mode))
LAYOUT(faults, offsetof(pn_board_t, faults))
LAYOUT(status, offsetof(pn_board_t, status))
LAYOUT(duty, offsetof(pn_board_t, duty))
LAYOUT(tick_count, offsetof(pn_board_t, tick_count))
LAYOUT(storage, offsetof(pn_board_t, storage))
LAYOUT(board_size, sizeof(pn_board_t))
/* the registers the device clock owns, which a power cycle of the board alone keeps (pn_board_reset) */
LAYOUT(reg_tick, offsetof(pn_board_t, storage) + PN_ACT_O_TICK)
LAYOUT(reg_last_lateness, offsetof(pn_board_t, storage) + PN_ACT_O_LAST_TICK_LATENESS_US)
LAYOUT(reg_max_lateness, offsetof(pn_board_t, storage) + PN_ACT_O_MAX_TICK_LATENESS_US)
