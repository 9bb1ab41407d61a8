/* hal_avr_actuator.c: an actuator board's valves, encoder, force ADC and non-volatile store on the
 * ATmega328P (the pin map is in pn_hal_avr.h). */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>

#include "pn_hal_avr.h"

#define ADC_CS (1u << PB0)

/* ---- valves: Timer0, phase-correct 8-bit PWM (0 is off, 255 fully open), 16 MHz / 256 / 510 = 122.5 Hz */

void hal_pwm_set(pn_hal_t *hal, int16_t duty)
{
    (void)hal;
    if (duty > 0) {
        OCR0B = 0;
        OCR0A = (uint8_t)(duty > 255 ? 255 : duty);
    } else {
        OCR0A = 0;
        OCR0B = (uint8_t)(duty < -255 ? 255 : -duty);
    }
}

/* ---- encoder: both edges of A (INT0) and B (INT1) counted, 4x quadrature ------------------------------ */

/* With A leading B counting up, an edge of A counts up when the two levels now differ, an edge of B when
 * they are equal. Each handler knows which line moved, so it needs only the levels now: an edge is lost
 * only when the other line moves before the handler runs (at most one interrupt's latency, about 200
 * cycles, so up to some 40,000 edges per second, 0.4 m/s at 0.01 mm; the actuator's top speed is 0.17). */
ISR(INT0_vect)
{
    uint8_t pins = PIND;
    if (((pins >> PD2) ^ (pins >> PD3)) & 1u) {
        pn_avr_hal.encoder++;
    } else {
        pn_avr_hal.encoder--;
    }
}

ISR(INT1_vect)
{
    uint8_t pins = PIND;
    if (((pins >> PD2) ^ (pins >> PD3)) & 1u) {
        pn_avr_hal.encoder--;
    } else {
        pn_avr_hal.encoder++;
    }
}

int32_t hal_encoder_read(pn_hal_t *hal)
{
    pn_irq_state_t s = hal_irq_save(); /* four bytes the handler changes */
    int32_t counts = hal->encoder;
    hal_irq_restore(s);
    return counts;
}

/* ---- force: the external 16-bit bipolar SPI ADC, n_p in the code's upper 11 bits ---------------------- */

static uint8_t spi_byte(void)
{
    SPDR = 0;
    while (!(SPSR & (1u << SPIF))) {
    }
    return SPDR;
}

int16_t hal_adc_read(pn_hal_t *hal)
{
    uint16_t code;
    (void)hal;
    PORTB &= (uint8_t)~ADC_CS;
    code = (uint16_t)((uint16_t)spi_byte() << 8);
    code |= spi_byte();
    PORTB |= ADC_CS;
    /* two's complement to offset binary, keep 11 bits, back to signed: floor(code / 32) without relying
     * on the implementation-defined right shift of a negative number */
    return (int16_t)((int16_t)((uint16_t)(code ^ 0x8000u) >> 5) - 1024);
}

/* ---- non-volatile store: the 1 KB EEPROM ------------------------------------------------------------- */

uint16_t hal_nv_size(pn_hal_t *hal)
{
    (void)hal;
    return (uint16_t)(E2END + 1u);
}

uint8_t hal_nv_read(pn_hal_t *hal, uint16_t offset, uint8_t *data, uint16_t len)
{
    if ((uint32_t)offset + len > hal_nv_size(hal)) {
        return PN_NV_RANGE;
    }
    eeprom_read_block(data, (const void *)(uintptr_t)offset, len);
    return PN_NV_OK;
}

uint8_t hal_nv_write(pn_hal_t *hal, uint16_t offset, const uint8_t *data, uint16_t len)
{
    uint16_t i;
    if ((uint32_t)offset + len > hal_nv_size(hal)) {
        return PN_NV_RANGE;
    }
    eeprom_update_block(data, (void *)(uintptr_t)offset, len);
    for (i = 0; i < len; i++) { /* read back: a worn cell keeps its old value */
        if (eeprom_read_byte((const uint8_t *)(uintptr_t)(offset + i)) != data[i]) {
            return PN_NV_FAILED;
        }
    }
    return PN_NV_OK;
}

/* ---- start-up ---------------------------------------------------------------------------------------- */

uint8_t pn_avr_address_jumpers(void)
{
    uint8_t bits;
    DDRC &= (uint8_t)~0x0Fu;
    PORTC |= 0x0Fu; /* pull-ups: an open jumper reads 1 */
    bits = (uint8_t)(~PINC & 0x0Fu);
    return (uint8_t)(0x10u + bits);
}

void pn_avr_hal_init_actuator(void)
{
    pn_avr_hal_init_common();
    /* valves: both outputs low (pn_avr_early drove them already), then the PWM on them */
    OCR0A = 0;
    OCR0B = 0;
    TCCR0A = (uint8_t)((1u << COM0A1) | (1u << COM0B1) | (1u << WGM00));
    TCCR0B = (uint8_t)(1u << CS02);
    /* encoder: inputs, any edge of either interrupts */
    DDRD &= (uint8_t)~((1u << PD2) | (1u << PD3));
    EICRA = (uint8_t)((1u << ISC00) | (1u << ISC10));
    EIFR = (uint8_t)((1u << INTF0) | (1u << INTF1));
    EIMSK = (uint8_t)((1u << INT0) | (1u << INT1));
    /* force ADC: SPI master, mode 0, 1 MHz; chip select high */
    PORTB |= ADC_CS;
    DDRB |= (uint8_t)(ADC_CS | (1u << PB2) | (1u << PB3) | (1u << PB5));
    SPCR = (uint8_t)((1u << SPE) | (1u << MSTR) | (1u << SPR0));
}
