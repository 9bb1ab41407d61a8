/* actuator_main.c: the actuator board image for the STM32G031 (flash with `make -C firmware/targets/m0
 * flash-actuator`, st-flash or STM32CubeProgrammer). The same start-up and loop as the ATmega328P's
 * (targets/avr/actuator_main.c): valves closed, a power-up settle with the encoder counting, the identity
 * and address from the non-volatile store's production block (else the jumpers on PA8..PA11), then the main
 * loop: watchdog, every waiting I2C write, asleep. */
#include "pn_actuator.h"
#include "pn_hal_m0.h"

#define POWER_UP_SETTLE 60u /* periods: 600 ms */

pn_actuator_t pn_m0_actuator;

int main(void)
{
    pn_board_identity_t identity;
    uint8_t address;
    pn_m0_hal_init_actuator();
    address = pn_actuator_identity(&pn_m0_hal, pn_m0_address_jumpers(), &identity);
    pn_m0_wait_periods(POWER_UP_SETTLE);
    pn_actuator_start(&pn_m0_actuator, &pn_m0_hal, address, &identity);
    pn_m0_i2c_slave_start(address);
    for (;;) {
        hal_watchdog_feed(&pn_m0_hal);
        pn_actuator_service(&pn_m0_actuator, &pn_m0_hal);
        hal_idle(&pn_m0_hal);
    }
}
