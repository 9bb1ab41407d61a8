/* pn_target.h for the Cortex-M0+ size build: markers are volatile stores to a word the linker keeps, so
 * the measured code is not optimised away; nothing watches them. */
#ifndef PN_TARGET_H
#define PN_TARGET_H

#include <stdint.h>

extern volatile uint32_t pn_target_marker;
#define PN_MARK_OPEN(k) (pn_target_marker = 2u * (k) + 1u)
#define PN_MARK_CLOSE(k) (pn_target_marker = 2u * (k) + 2u)
#define PN_REPORT(v) (pn_target_marker = 0x100u | (uint32_t)(v))
#define PN_HALT()                                                                                   \
    do {                                                                                            \
    } while (1)

#endif /* PN_TARGET_H */
