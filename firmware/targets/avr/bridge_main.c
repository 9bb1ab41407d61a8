/* bridge_main.c: the bridge image for an ATmega328P (an Uno on the host's USB serial; flash with `make -C
 * firmware/targets/avr flash-bridge`). Start-up: the UART at PN_AVR_BAUD and the I2C master, a settle
 * period for the boards' own start-up, the bus scan (pn_bridge_init), then the main loop: the watchdog fed,
 * the host's bytes decoded and served, one device tick per 10 ms period, asleep until an interrupt.
 * PN_BRIDGE_MAX_BOARDS (the Makefile's BRIDGE_BOARDS) sizes what the bridge keeps per board. */
#include <avr/interrupt.h>

#include "pn_bridge.h"
#include "pn_hal_avr.h"

#ifndef PN_AVR_BAUD
#define PN_AVR_BAUD 115200uL
#endif
#define BOARDS_SETTLE 70u /* periods: the boards take 600 ms to join the bus after power-up */

pn_bridge_t pn_avr_bridge;

int main(void)
{
    static const pn_board_identity_t identity = {
        PNEUMO_BRIDGE_ADDRESS, PN_FW_BRIDGE_CAPABILITIES & ~PNEUMO_CAP_SIMULATED,
        PN_FW_FIRMWARE_MAJOR, PN_FW_FIRMWARE_MINOR, PN_FW_FIRMWARE_PATCH, PNEUMO_TARGET_AVR, 0u};
    pn_avr_hal_init_bridge(PN_AVR_BAUD);
    sei();
    pn_avr_wait_periods(BOARDS_SETTLE);
    pn_bridge_init(&pn_avr_bridge, &pn_avr_hal, &identity);
    (void)pn_bridge_set(&pn_avr_bridge, PN_BRG_BAUD, PN_AVR_BAUD);
    (void)hal_tick_take(&pn_avr_hal); /* ticks start now, not at power-up */
    for (;;) {
        hal_watchdog_feed(&pn_avr_hal);
        pn_bridge_service(&pn_avr_bridge, &pn_avr_hal);
        hal_idle(&pn_avr_hal);
    }
}
