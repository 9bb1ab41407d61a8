/* hal_avr_core.c: the ATmega328P's critical sections, tick timer, idle, watchdog and start-up safety. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "pn_hal_avr.h"

#define PERIOD_TIMER_COUNTS 2500u /* Timer1 at 16 MHz / 64 = 4 us per count: 10 ms */
#define US_PER_TIMER_COUNT 4u

PN_STATIC_ASSERT(PERIOD_TIMER_COUNTS * US_PER_TIMER_COUNT == PN_FW_US_PER_TICK, timer1_period_is_one_tick);

struct pn_hal pn_avr_hal;

/* Runs before .data and .bss are set up (the .init3 section, after the stack and the zero register): a
 * watchdog reset leaves the watchdog running at its shortest timeout, which would reset the MCU again
 * during start-up, so it goes first (MCUSR cleared, then the timed WDCE sequence); then the valve pins
 * are driven low. In assembly: a C function there would need to be naked, which -fstack-usage refuses. */
__asm__(".pushsection .init3,\"ax\",@progbits\n"
        "out 0x34, r1\n"                          /* MCUSR = 0 */
        "ldi r24, 0x18\n"                         /* WDCE | WDE */
        "sts 0x60, r24\n"                         /* WDTCSR: change enable ... */
        "sts 0x60, r1\n"                          /* ... watchdog off, within 4 cycles */
        "cbi 0x0b, 5\n"                           /* PORTD5, PORTD6 low */
        "cbi 0x0b, 6\n"
        "sbi 0x0a, 5\n"                           /* DDRD5, DDRD6: outputs */
        "sbi 0x0a, 6\n"
        ".popsection\n");

pn_irq_state_t hal_irq_save(void)
{
    pn_irq_state_t state = SREG;
    cli();
    return state;
}

void hal_irq_restore(pn_irq_state_t state)
{
    SREG = state;
}

ISR(TIMER1_COMPA_vect)
{
    pn_avr_hal.period_count++;
    if (pn_avr_hal.periods != 255u) {
        pn_avr_hal.periods++;
    }
    pn_avr_hal.pending = 1;
}

uint8_t hal_tick_take(pn_hal_t *hal)
{
    pn_irq_state_t s = hal_irq_save();
    uint8_t n = hal->periods;
    hal->periods = 0;
    hal_irq_restore(s);
    return n;
}

uint16_t hal_time_us(pn_hal_t *hal)
{
    pn_irq_state_t s = hal_irq_save();
    uint16_t periods = hal->period_count;
    uint16_t counts = TCNT1;
    if (TIFR1 & (1u << OCF1A)) { /* the period ended while interrupts were off: not yet counted */
        periods++;
        counts = TCNT1;
    }
    hal_irq_restore(s);
    return (uint16_t)(periods * (uint16_t)PN_FW_US_PER_TICK + counts * US_PER_TIMER_COUNT);
}

void hal_idle(pn_hal_t *hal)
{
    cli();
    if (hal->pending) {
        hal->pending = 0;
        sei();
        return;
    }
    /* sei takes effect after the next instruction, so no interrupt can slip in between the test above
     * and the sleep: one that is due wakes the sleep at once */
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
}

void hal_watchdog_feed(pn_hal_t *hal)
{
    (void)hal;
    wdt_reset();
}

void pn_avr_wait_periods(uint8_t periods)
{
    uint16_t start = pn_avr_hal.period_count;
    while ((uint16_t)(pn_avr_hal.period_count - start) < periods) {
        wdt_reset();
        hal_idle(&pn_avr_hal);
    }
}

void pn_avr_hal_init_common(void)
{
    set_sleep_mode(SLEEP_MODE_IDLE); /* timers, TWI, UART and the pin interrupts keep running */
    TCCR1A = 0;
    TCNT1 = 0;
    OCR1A = PERIOD_TIMER_COUNTS - 1u;
    TIMSK1 = (uint8_t)(1u << OCIE1A);
    TCCR1B = (uint8_t)((1u << WGM12) | (1u << CS11) | (1u << CS10)); /* CTC, clk / 64 */
    wdt_enable(WDTO_120MS);
}
