/* pn_target.h for the ATmega328P: markers and reported values go to the general-purpose I/O registers
 * GPIOR0 and GPIOR1, which cost one OUT instruction and which simavr lets a harness watch. */
#ifndef PN_TARGET_H
#define PN_TARGET_H

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#define PN_MARK_OPEN(k) (GPIOR0 = (uint8_t)(2u * (k) + 1u))
#define PN_MARK_CLOSE(k) (GPIOR0 = (uint8_t)(2u * (k) + 2u))
#define PN_REPORT(v) (GPIOR1 = (uint8_t)(v))
#define PN_HALT()                                                                                   \
    do {                                                                                            \
        cli();                                                                                      \
        sleep_enable();                                                                             \
        sleep_cpu();                                                                                \
    } while (1)

#endif /* PN_TARGET_H */
