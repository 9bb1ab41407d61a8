/* actuator_main.c: the actuator board image for an ATmega328P (flash with `make -C firmware/targets/avr
 * flash-actuator`; docs/firmware.md, "Flashing an Uno").
 *
 * Start-up: valves closed (pn_avr_early, before anything else), peripherals on, then POWER_UP_SETTLE
 * periods with interrupts on but off the bus, in which the force ADC's reference settles and the encoder
 * already counts; then the board reads its sensors once, joins the bus, and runs its main loop for ever:
 * the watchdog fed, every waiting I2C write handled (pn_actuator_service: answers built, the control period
 * run on the TICK general call), then asleep until an interrupt.
 *
 * The encoder counts from zero at power-up: power the board with the rod at the end taken as position 0
 * (retracted), as the emulator's harness does (it moves the rod's start position in as encoder edges while
 * the board settles). The identity and the I2C address are the EEPROM's production block
 * (pn_actuator_identity; avrdude -U eeprom:w:...), else the address the jumpers on A0..A3 select. */
#include <avr/interrupt.h>

#include "pn_actuator.h"
#include "pn_hal_avr.h"

#define POWER_UP_SETTLE 60u /* periods: 600 ms */

/* The board (global so that a debugger, or the emulator's simavr harness, finds its live state). */
pn_actuator_t pn_avr_actuator;

int main(void)
{
    pn_board_identity_t identity;
    uint8_t address;
    pn_avr_hal_init_actuator();
    address = pn_actuator_identity(&pn_avr_hal, pn_avr_address_jumpers(), &identity);
    sei();
    pn_avr_wait_periods(POWER_UP_SETTLE);
    pn_actuator_start(&pn_avr_actuator, &pn_avr_hal, address, &identity);
    pn_avr_i2c_slave_start(address);
    for (;;) {
        hal_watchdog_feed(&pn_avr_hal);
        pn_actuator_service(&pn_avr_actuator, &pn_avr_hal);
        hal_idle(&pn_avr_hal);
    }
}
