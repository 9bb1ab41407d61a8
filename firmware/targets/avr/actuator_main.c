/* actuator_main.c: the actuator board image for an ATmega328P (flash with `make -C firmware/targets/avr
 * flash-actuator`; docs/firmware.md, "Flashing an Uno").
 *
 * Start-up: valves closed (pn_avr_early, before anything else), peripherals on, then POWER_UP_SETTLE
 * periods with interrupts on but off the bus, in which the force ADC's reference settles and the encoder
 * already counts; then the board reads its sensors once, joins the bus at the address its jumpers select,
 * and runs its main loop for ever: the watchdog fed, every waiting I2C write handled (pn_actuator_service:
 * answers built, the control period run on the TICK general call), then asleep until an interrupt.
 *
 * The encoder counts from zero at power-up: power the board with the rod at the end taken as position 0
 * (retracted), as the emulator's harness does (it moves the rod's start position in as encoder edges while
 * the board settles).
 *
 * The identity (BOARD_ID, CAPABILITIES and the I2C address) is production data in the EEPROM's last
 * IDENTITY_BYTES, written once per board (avrdude -U eeprom:w:...); without a valid block the board takes
 * BOARD_ID = its address, the image's own capabilities, and the address its jumpers on A0..A3 select
 * (0x10 + 0..15). The emulator writes its devices' identity there, SIMULATED included. */
#include <avr/eeprom.h>
#include <avr/interrupt.h>

#include "pn_actuator.h"
#include "pn_hal_avr.h"

#define POWER_UP_SETTLE 60u /* periods: 600 ms */
#define IDENTITY_BYTES 10u  /* board_id u32, capabilities u16, address u8, 0xFF, check u16 (little-endian) */
#define IDENTITY_AT ((uint16_t)(E2END + 1u - IDENTITY_BYTES))

/* The board (global so that a debugger, or the emulator's simavr harness, finds its live state). */
pn_actuator_t pn_avr_actuator;

/* The identity block's address, or 0 when the block is erased or damaged (id keeps the fallback). */
static uint8_t read_identity(pn_board_identity_t *id)
{
    uint8_t block[IDENTITY_BYTES];
    uint16_t sum = 0;
    uint8_t i;
    if (hal_nv_read(&pn_avr_hal, IDENTITY_AT, block, IDENTITY_BYTES) != PN_NV_OK) {
        return 0;
    }
    for (i = 0; i < IDENTITY_BYTES - 2u; i++) {
        sum = (uint16_t)(sum + block[i]);
    }
    if ((uint16_t)~sum != (uint16_t)(block[8] | (uint16_t)block[9] << 8) || block[6] < PNEUMO_ACTUATOR_ADDRESS_MIN ||
        block[6] > PNEUMO_ACTUATOR_ADDRESS_MAX) {
        return 0; /* erased or never written */
    }
    id->board_id = (uint32_t)block[0] | (uint32_t)block[1] << 8 | (uint32_t)block[2] << 16 |
                   (uint32_t)block[3] << 24;
    id->capabilities = (uint16_t)(block[4] | (uint16_t)block[5] << 8);
    return block[6];
}

int main(void)
{
    pn_board_identity_t identity;
    uint8_t address = pn_avr_address_jumpers();
    uint8_t programmed;
    identity.firmware_major = PN_FW_FIRMWARE_MAJOR;
    identity.firmware_minor = PN_FW_FIRMWARE_MINOR;
    identity.firmware_patch = PN_FW_FIRMWARE_PATCH;
    identity.board_id = address;
    identity.capabilities = (uint16_t)(PN_FW_BOARD_CAPABILITIES & ~PNEUMO_CAP_SIMULATED);
    pn_avr_hal_init_actuator();
    programmed = read_identity(&identity);
    if (programmed != 0u) {
        address = programmed;
    }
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
