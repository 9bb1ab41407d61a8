/* bridge_main.c: the bridge image for the STM32G031 (a NUCLEO-G031K8 on the host's USB through its
 * ST-LINK virtual COM port, which does not reset the board when the port opens). The same start-up and loop
 * as the ATmega328P's bridge (targets/avr/bridge_main.c). */
#include "pn_bridge.h"
#include "pn_hal_m0.h"

#ifndef PN_M0_BAUD
#define PN_M0_BAUD 115200uL
#endif
#define BOARDS_SETTLE 70u /* periods: the boards take 600 ms to join the bus after power-up */

pn_bridge_t pn_m0_bridge;

int main(void)
{
    static const pn_board_identity_t identity = {
        PNEUMO_BRIDGE_ADDRESS, PN_FW_BRIDGE_CAPABILITIES & ~PNEUMO_CAP_SIMULATED,
        PN_FW_FIRMWARE_MAJOR, PN_FW_FIRMWARE_MINOR, PN_FW_FIRMWARE_PATCH, PNEUMO_TARGET_M0, 0u};
    pn_m0_hal_init_bridge(PN_M0_BAUD);
    pn_m0_wait_periods(BOARDS_SETTLE);
    pn_bridge_init(&pn_m0_bridge, &pn_m0_hal, &identity);
    (void)pn_bridge_set(&pn_m0_bridge, PN_BRG_BAUD, PN_M0_BAUD);
    (void)hal_tick_take(&pn_m0_hal);
    for (;;) {
        hal_watchdog_feed(&pn_m0_hal);
        pn_bridge_service(&pn_m0_bridge, &pn_m0_hal);
        hal_idle(&pn_m0_hal);
    }
}
