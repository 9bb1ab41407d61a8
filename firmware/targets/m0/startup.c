/* startup.c: the STM32G031's vector table (RM0444 table 47: 16 core entries, 32 interrupts), the reset
 * handler (.data copied from flash, .bss zeroed, then main) and a default handler that parks a stray
 * interrupt in a loop the watchdog ends. Every interrupt but the ones an image defines is the default. */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void pn_reset_handler(void);
void pn_default_handler(void);
volatile uint32_t pn_target_marker; /* the measurement images' markers (pn_target.h) */

void pn_default_handler(void)
{
    for (;;) {
    }
}

#define WEAK_HANDLER(name) void name(void) __attribute__((weak, alias("pn_default_handler")));
WEAK_HANDLER(NMI_Handler)
WEAK_HANDLER(HardFault_Handler)
WEAK_HANDLER(SVC_Handler)
WEAK_HANDLER(PendSV_Handler)
WEAK_HANDLER(SysTick_Handler)
WEAK_HANDLER(I2C1_IRQHandler)
WEAK_HANDLER(USART2_IRQHandler)

typedef void (*pn_vector_t)(void);

__attribute__((section(".vectors"), used)) static const pn_vector_t vectors[16 + 32] = {
    (pn_vector_t)(uintptr_t)&_estack,
    pn_reset_handler,
    NMI_Handler,
    HardFault_Handler,
    [11] = SVC_Handler,
    [14] = PendSV_Handler,
    [15] = SysTick_Handler,
    [16 + 0] = pn_default_handler, /* WWDG */
    [16 + 1] = pn_default_handler,
    [16 + 2] = pn_default_handler,
    [16 + 3] = pn_default_handler,
    [16 + 4] = pn_default_handler,
    [16 + 5] = pn_default_handler,
    [16 + 6] = pn_default_handler,
    [16 + 7] = pn_default_handler,
    [16 + 8] = pn_default_handler,
    [16 + 9] = pn_default_handler,
    [16 + 10] = pn_default_handler,
    [16 + 11] = pn_default_handler,
    [16 + 12] = pn_default_handler,
    [16 + 13] = pn_default_handler,
    [16 + 14] = pn_default_handler,
    [16 + 15] = pn_default_handler, /* TIM2: counts in hardware, no interrupt */
    [16 + 16] = pn_default_handler, /* TIM3 */
    [16 + 17] = pn_default_handler,
    [16 + 18] = pn_default_handler,
    [16 + 19] = pn_default_handler,
    [16 + 20] = pn_default_handler,
    [16 + 21] = pn_default_handler,
    [16 + 22] = pn_default_handler,
    [16 + 23] = I2C1_IRQHandler,
    [16 + 24] = pn_default_handler,
    [16 + 25] = pn_default_handler, /* SPI1: polled */
    [16 + 26] = pn_default_handler,
    [16 + 27] = pn_default_handler,
    [16 + 28] = USART2_IRQHandler,
    [16 + 29] = pn_default_handler,
    [16 + 30] = pn_default_handler,
    [16 + 31] = pn_default_handler,
};

void pn_reset_handler(void)
{
    uint32_t *src = &_sidata;
    uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; dst++) {
        *dst = 0;
    }
    (void)main();
    for (;;) {
    }
}
