/* hal_m0_core.c: the Cortex-M0+ board's critical sections, tick timer (SysTick), idle and watchdog. */
#include "pn_hal_m0.h"
#include "stm32g0.h"

#define CORE_HZ 16000000u
#define TICK_RELOAD (CORE_HZ / 1000000u * PN_FW_US_PER_TICK - 1u) /* 159,999: a 24-bit reload */

PN_STATIC_ASSERT(TICK_RELOAD < 0x01000000u, systick_reload_fits_24_bits);

struct pn_hal pn_m0_hal;

pn_irq_state_t hal_irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask" : "=r"(primask));
    __asm__ volatile("cpsid i" ::: "memory");
    return (pn_irq_state_t)(primask & 1u);
}

void hal_irq_restore(pn_irq_state_t state)
{
    if (!(state & 1u)) {
        __asm__ volatile("cpsie i" ::: "memory");
    }
}

void SysTick_Handler(void);
void SysTick_Handler(void)
{
    pn_m0_hal.period_count++;
    if (pn_m0_hal.periods != 255u) {
        pn_m0_hal.periods++;
    }
    pn_m0_hal.pending = 1;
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
    uint32_t down = SYST_CVR;
    if (SYST_CSR & (1u << 16)) { /* COUNTFLAG: the period ended while interrupts were off */
        periods++;
        down = SYST_CVR;
    }
    hal_irq_restore(s);
    return (uint16_t)(periods * (uint16_t)PN_FW_US_PER_TICK + (TICK_RELOAD - down) / (CORE_HZ / 1000000u));
}

void hal_idle(pn_hal_t *hal)
{
    __asm__ volatile("cpsid i" ::: "memory");
    if (hal->pending) {
        hal->pending = 0;
    } else {
        __asm__ volatile("wfi"); /* a pending interrupt wakes it even with PRIMASK set: no lost wake-up */
    }
    __asm__ volatile("cpsie i" ::: "memory");
}

void hal_watchdog_feed(pn_hal_t *hal)
{
    (void)hal;
    IWDG_KR = 0xAAAAu;
}

void pn_m0_wait_periods(uint8_t periods)
{
    uint16_t start = pn_m0_hal.period_count;
    while ((uint16_t)(pn_m0_hal.period_count - start) < periods) {
        hal_watchdog_feed(&pn_m0_hal);
        hal_idle(&pn_m0_hal);
    }
}

void pn_m0_hal_init_common(void)
{
    RCC_IOPENR |= 0x3u; /* GPIOA, GPIOB */
    SYST_RVR = TICK_RELOAD;
    SYST_CVR = 0;
    SYST_CSR = 0x7u; /* core clock, interrupt, on */
    /* the independent watchdog on its 32 kHz oscillator: /32 = 1 ms a count, 120 ms */
    IWDG_KR = 0xCCCCu;
    IWDG_KR = 0x5555u;
    IWDG_PR = 3u;
    IWDG_RLR = 120u;
    while (IWDG_SR != 0u) {
    }
    IWDG_KR = 0xAAAAu;
}
