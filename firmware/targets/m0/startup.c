/* startup.c: the smallest Cortex-M0+ start-up that makes the size build a real image: the vector table
 * (initial stack pointer, reset handler), .data copied from flash, .bss zeroed, then main. */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void pn_reset_handler(void);
volatile uint32_t pn_target_marker;

__attribute__((section(".vectors"), used)) static const uintptr_t vectors[2] = {
    (uintptr_t)&_estack,
    (uintptr_t)&pn_reset_handler,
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
