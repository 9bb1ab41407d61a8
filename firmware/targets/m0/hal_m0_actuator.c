/* hal_m0_actuator.c: an actuator board's valves (TIM3 PWM), encoder (TIM2 in encoder mode), force ADC (SPI1)
 * and non-volatile store (the last flash page) on the STM32G031 (pin map: pn_hal_m0.h). */
#include "pn_hal_m0.h"
#include "stm32g0.h"

#define ADC_CS (1u << 0) /* PB0 */
#define NV_PAGE 31u
#define NV_ADDRESS (0x08000000u + NV_PAGE * 2048u)

PN_STATIC_ASSERT(PN_M0_NV_BYTES % 8u == 0u, the_store_is_whole_double_words);

static void pin_mode(uint32_t port, uint8_t pin, uint32_t mode, uint32_t alternate)
{
    GPIO_MODER(port) = (GPIO_MODER(port) & ~(3u << (2u * pin))) | (mode << (2u * pin));
    if (pin < 8u) {
        GPIO_AFRL(port) = (GPIO_AFRL(port) & ~(0xFu << (4u * pin))) | (alternate << (4u * pin));
    } else {
        GPIO_AFRH(port) = (GPIO_AFRH(port) & ~(0xFu << (4u * (pin - 8u)))) | (alternate << (4u * (pin - 8u)));
    }
}

/* ---- valves: TIM3 PWM mode 1, 255 counts a period (255 is fully open), 16 MHz / 512 / 255 = 122.5 Hz ---- */

void hal_pwm_set(pn_hal_t *hal, int16_t duty)
{
    (void)hal;
    if (duty > 0) {
        TIM_CCR2(TIM3_BASE) = 0;
        TIM_CCR1(TIM3_BASE) = (uint32_t)(duty > 255 ? 255 : duty);
    } else {
        TIM_CCR1(TIM3_BASE) = 0;
        TIM_CCR2(TIM3_BASE) = (uint32_t)(duty < -255 ? 255 : -duty);
    }
}

/* ---- encoder: TIM2 counts every edge of A and B in hardware (encoder mode 3) ------------------------- */

int32_t hal_encoder_read(pn_hal_t *hal)
{
    (void)hal;
    return (int32_t)TIM_CNT(TIM2_BASE); /* one 32-bit read: nothing for an interrupt to tear */
}

/* ---- force: the external 16-bit bipolar SPI ADC, n_p in the code's upper 11 bits ---------------------- */

static uint8_t spi_byte(void)
{
    while (!(SPI_SR & (1u << 1))) {
    }
    SPI_DR8 = 0;
    while (!(SPI_SR & (1u << 0))) {
    }
    return SPI_DR8;
}

int16_t hal_adc_read(pn_hal_t *hal)
{
    uint16_t code;
    (void)hal;
    GPIO_BSRR(GPIOB_BASE) = ADC_CS << 16;
    code = (uint16_t)((uint16_t)spi_byte() << 8);
    code |= spi_byte();
    while (SPI_SR & (1u << 7)) {
    }
    GPIO_BSRR(GPIOB_BASE) = ADC_CS;
    return (int16_t)((int16_t)((uint16_t)(code ^ 0x8000u) >> 5) - 1024);
}

/* ---- non-volatile store: the first PN_M0_NV_BYTES of the last flash page ------------------------------ */

uint16_t hal_nv_size(pn_hal_t *hal)
{
    (void)hal;
    return PN_M0_NV_BYTES;
}

uint8_t hal_nv_read(pn_hal_t *hal, uint16_t offset, uint8_t *data, uint16_t len)
{
    const volatile uint8_t *page = (const volatile uint8_t *)NV_ADDRESS;
    uint16_t i;
    if ((uint32_t)offset + len > hal_nv_size(hal)) {
        return PN_NV_RANGE;
    }
    for (i = 0; i < len; i++) {
        data[i] = page[offset + i];
    }
    return PN_NV_OK;
}

static uint8_t flash_wait(void)
{
    while (FLASH_SR & (1u << 16)) { /* BSY1 */
    }
    if (FLASH_SR & FLASH_SR_ERRORS) {
        FLASH_SR = FLASH_SR_ERRORS;
        return 0;
    }
    return 1;
}

/* RM0444 3.3.7/3.3.8: unlock, erase the page, program it back double word by double word, lock. */
uint8_t hal_nv_write(pn_hal_t *hal, uint16_t offset, const uint8_t *data, uint16_t len)
{
    static uint32_t copy[PN_M0_NV_BYTES / 4u];
    const volatile uint32_t *page = (const volatile uint32_t *)NV_ADDRESS;
    uint8_t *bytes = (uint8_t *)copy;
    uint8_t ok = 1;
    uint16_t i;
    pn_irq_state_t s;
    if ((uint32_t)offset + len > hal_nv_size(hal)) {
        return PN_NV_RANGE;
    }
    for (i = 0; i < PN_M0_NV_BYTES / 4u; i++) {
        copy[i] = page[i];
    }
    for (i = 0; i < len; i++) {
        bytes[offset + i] = data[i];
    }
    s = hal_irq_save();
    FLASH_KEYR = 0x45670123u;
    FLASH_KEYR = 0xCDEF89ABu;
    ok = flash_wait();
    FLASH_CR = (NV_PAGE << 3) | (1u << 1); /* PER, the page */
    FLASH_CR |= 1u << 16;                 /* STRT */
    ok = (uint8_t)(flash_wait() && ok);
    FLASH_CR = 1u << 0; /* PG */
    for (i = 0; ok && i < PN_M0_NV_BYTES / 4u; i += 2u) {
        REG32(NV_ADDRESS + 4u * i) = copy[i];
        REG32(NV_ADDRESS + 4u * i + 4u) = copy[i + 1u];
        ok = flash_wait();
        hal_watchdog_feed(hal);
    }
    FLASH_CR = 1u << 31; /* LOCK */
    hal_irq_restore(s);
    for (i = 0; ok && i < len; i++) {
        ok = (uint8_t)(((const volatile uint8_t *)NV_ADDRESS)[offset + i] == data[i]);
    }
    return ok ? PN_NV_OK : PN_NV_FAILED;
}

/* ---- start-up ---------------------------------------------------------------------------------------- */

uint8_t pn_m0_address_jumpers(void)
{
    uint8_t pin;
    uint32_t idr;
    for (pin = 8; pin < 12u; pin++) {
        pin_mode(GPIOA_BASE, pin, 0u, 0u);
        GPIO_PUPDR(GPIOA_BASE) = (GPIO_PUPDR(GPIOA_BASE) & ~(3u << (2u * pin))) | (1u << (2u * pin));
    }
    idr = GPIO_IDR(GPIOA_BASE);
    return (uint8_t)(0x10u + (~(idr >> 8) & 0x0Fu));
}

void pn_m0_hal_init_actuator(void)
{
    pn_m0_hal_init_common();
    RCC_APBENR1 |= (1u << 0) | (1u << 1) | (1u << 21); /* TIM2, TIM3, I2C1 */
    RCC_APBENR2 |= 1u << 12;                            /* SPI1 */
    /* valves: compare 0 (closed) before the pins become the timer's */
    TIM_PSC(TIM3_BASE) = 511u;
    TIM_ARR(TIM3_BASE) = 254u;
    TIM_CCR1(TIM3_BASE) = 0;
    TIM_CCR2(TIM3_BASE) = 0;
    TIM_CCMR1(TIM3_BASE) = (6u << 4) | (1u << 3) | (6u << 12) | (1u << 11); /* PWM mode 1, preload */
    TIM_CCER(TIM3_BASE) = (1u << 0) | (1u << 4);
    TIM_EGR(TIM3_BASE) = 1u;
    TIM_CR1(TIM3_BASE) = (1u << 7) | (1u << 0);
    pin_mode(GPIOA_BASE, 6, 2u, 1u);
    pin_mode(GPIOA_BASE, 7, 2u, 1u);
    /* encoder: TI1 and TI2 inputs, encoder mode 3, the full 32-bit range */
    TIM_CCMR1(TIM2_BASE) = (1u << 0) | (1u << 8);
    TIM_SMCR(TIM2_BASE) = 3u;
    TIM_ARR(TIM2_BASE) = 0xFFFFFFFFu;
    TIM_CNT(TIM2_BASE) = 0;
    TIM_CR1(TIM2_BASE) = 1u;
    pin_mode(GPIOA_BASE, 0, 2u, 2u);
    pin_mode(GPIOA_BASE, 1, 2u, 2u);
    /* force ADC: SPI1 master, mode 0, 16 MHz / 16 = 1 MHz, 8-bit frames, software chip select */
    GPIO_BSRR(GPIOB_BASE) = ADC_CS;
    pin_mode(GPIOB_BASE, 0, 1u, 0u);
    pin_mode(GPIOB_BASE, 3, 2u, 0u);
    pin_mode(GPIOB_BASE, 4, 2u, 0u);
    pin_mode(GPIOB_BASE, 5, 2u, 0u);
    SPI_CR2 = (7u << 8) | (1u << 12);
    SPI_CR1 = (1u << 2) | (3u << 3) | (1u << 6) | (1u << 8) | (1u << 9);
}
