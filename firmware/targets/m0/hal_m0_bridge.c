/* hal_m0_bridge.c: the bridge's host link (USART2, interrupt-driven through two rings) and its I2C master
 * (I2C1, polled from the main loop with the bus timing of protocol/i2c.py) on the STM32G031. */
#include "pn_hal_m0.h"
#include "stm32g0.h"

#define CORE_HZ 16000000u
#define ISR_TXIS (1u << 1)
#define ISR_RXNE (1u << 2)
#define ISR_NACKF (1u << 4)
#define ISR_STOPF (1u << 5)
#define ISR_TC (1u << 6)
#define ISR_TCR (1u << 7)
#define CR2_RD_WRN (1u << 10)
#define CR2_START (1u << 13)
#define CR2_RELOAD (1u << 24)
#define CR2_AUTOEND (1u << 25)
#define ICR_ALL 0x3F38u
#define BYTE_TIMEOUT_US 1000u
#define USART_RXNE (1u << 5)
#define USART_TXE (1u << 7)
#define USART_TXEIE (1u << 7)

/* ---- USART2 ------------------------------------------------------------------------------------------ */

void USART2_IRQHandler(void);
void USART2_IRQHandler(void)
{
    uint32_t isr = USART_ISR;
    uint8_t byte;
    if (isr & USART_RXNE) {
        (void)pn_ring_put(&pn_m0_hal.uart_in, (uint8_t)USART_RDR); /* a full ring loses it: the decoder resyncs */
        pn_m0_hal.pending = 1;
    }
    if (isr & (1u << 3)) {
        USART_ICR = 1u << 3; /* overrun: the byte is lost, the flag cleared */
    }
    if ((isr & USART_TXE) && (USART_CR1 & USART_TXEIE)) {
        if (pn_ring_get(&pn_m0_hal.uart_out, &byte)) {
            USART_TDR = byte;
        } else {
            USART_CR1 &= ~USART_TXEIE;
        }
    }
}

uint8_t hal_uart_read(pn_hal_t *hal, uint8_t *byte)
{
    return pn_ring_get(&hal->uart_in, byte);
}

uint8_t hal_uart_write(pn_hal_t *hal, const uint8_t *data, uint8_t len)
{
    uint8_t i;
    for (i = 0; i < len; i++) {
        while (!pn_ring_put(&hal->uart_out, data[i])) {
            USART_CR1 |= USART_TXEIE; /* full: the handler sends meanwhile (a frame is whole) */
        }
        USART_CR1 |= USART_TXEIE;
    }
    return len;
}

/* ---- I2C1 master ----------------------------------------------------------------------------------------- */

static uint16_t since(uint16_t start)
{
    return (uint16_t)(hal_time_us(&pn_m0_hal) - start);
}

/* Wait for one of `flags`: 1, or 0 on a NACK or a stuck bus. */
static uint8_t wait_for(uint32_t flags)
{
    uint16_t start = hal_time_us(&pn_m0_hal);
    while (!(I2C_ISR & flags)) {
        if ((I2C_ISR & ISR_NACKF) || since(start) > BYTE_TIMEOUT_US) {
            return 0;
        }
    }
    return 1;
}

static void wait_us(uint16_t us)
{
    uint16_t start = hal_time_us(&pn_m0_hal);
    while (since(start) < us) {
        hal_watchdog_feed(&pn_m0_hal);
    }
}

/* A NACK or a failure: the peripheral sends the STOP itself after a NACK; wait for it, clear the flags. */
static void abandon(void)
{
    uint16_t start = hal_time_us(&pn_m0_hal);
    while (!(I2C_ISR & ISR_STOPF) && since(start) < BYTE_TIMEOUT_US) {
    }
    I2C_ICR = ICR_ALL;
}

static uint8_t write_phase(uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t then_read, uint16_t start)
{
    uint8_t i;
    for (;;) {
        uint8_t ok = 1;
        I2C_ICR = ICR_ALL;
        I2C_CR2 = ((uint32_t)address << 1) | ((uint32_t)tx_len << 16) | CR2_START | (then_read ? 0u : CR2_AUTOEND);
        for (i = 0; ok && i < tx_len; i++) {
            ok = wait_for(ISR_TXIS);
            if (ok) {
                I2C_TXDR = tx[i];
            }
        }
        if (ok) {
            ok = wait_for(then_read ? ISR_TC : ISR_STOPF);
        }
        if (ok) {
            I2C_ICR = ICR_ALL;
            return PN_I2C_ACK;
        }
        abandon();
        if (i > 1u) {
            return PN_I2C_TIMEOUT; /* a data byte NACKed: the device dropped the write */
        }
        if (since(start) > PNEUMO_I2C_ANSWER_TIMEOUT_US) {
            return PN_I2C_NACK;
        }
        wait_us(PNEUMO_I2C_POLL_US);
    }
}

/* Read [length] (RELOAD: the master acknowledges it and waits), then that many bytes, or one dummy byte
 * for the busy answer, the last one NACKed and the STOP sent by the peripheral (AUTOEND). */
static uint8_t read_once(uint8_t address, uint8_t *rx, uint8_t rx_len, uint8_t *length)
{
    uint8_t i;
    uint8_t more;
    I2C_CR2 = ((uint32_t)address << 1) | CR2_RD_WRN | (1u << 16) | CR2_RELOAD | CR2_START;
    if (!wait_for(ISR_RXNE)) {
        return 0;
    }
    *length = (uint8_t)I2C_RXDR;
    if (!wait_for(ISR_TCR)) {
        return 0;
    }
    more = *length == 0u ? 1u : *length;
    I2C_CR2 = ((uint32_t)address << 1) | CR2_RD_WRN | ((uint32_t)more << 16) | CR2_AUTOEND;
    for (i = 1; i <= more; i++) {
        uint8_t byte;
        if (!wait_for(ISR_RXNE)) {
            return 0;
        }
        byte = (uint8_t)I2C_RXDR;
        if (*length != 0u && i < rx_len) {
            rx[i] = byte;
        }
    }
    return wait_for(ISR_STOPF);
}

uint8_t hal_i2c_transfer(pn_hal_t *hal, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                         uint8_t rx_len)
{
    uint16_t start = hal_time_us(hal);
    uint8_t status = write_phase(address, tx, tx_len, (uint8_t)(rx_len > 0u), start);
    uint8_t length = 0;
    if (status != PN_I2C_ACK || rx_len == 0u) {
        return status;
    }
    for (;;) {
        uint8_t ok = read_once(address, rx, rx_len, &length);
        I2C_ICR = ICR_ALL;
        if (ok && length != 0u) {
            rx[0] = length;
            return PN_I2C_ACK;
        }
        if (!ok) {
            abandon();
        }
        if (since(start) > PNEUMO_I2C_ANSWER_TIMEOUT_US) {
            rx[0] = 0;
            return PN_I2C_TIMEOUT;
        }
        wait_us(PNEUMO_I2C_POLL_US);
    }
}

/* ---- start-up ---------------------------------------------------------------------------------------- */

void pn_m0_hal_init_bridge(uint32_t baud)
{
    pn_m0_hal_init_common();
    RCC_APBENR1 |= (1u << 17) | (1u << 21); /* USART2, I2C1 */
    pn_ring_init(&pn_m0_hal.uart_in);
    pn_ring_init(&pn_m0_hal.uart_out);
    /* PA2 TX, PA3 RX: alternate function 1 */
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 4)) | (0xAu << 4);
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~(0xFFu << 8)) | (0x11u << 8);
    USART_BRR = (CORE_HZ + baud / 2u) / baud;
    USART_CR1 = (1u << 5) | (1u << 3) | (1u << 2) | (1u << 0);
    NVIC_ISER = 1u << IRQ_USART2;
    /* PB6 SCL, PB7 SDA: alternate function 6, open drain */
    GPIO_MODER(GPIOB_BASE) = (GPIO_MODER(GPIOB_BASE) & ~(0xFu << 12)) | (0xAu << 12);
    REG32(GPIOB_BASE + 0x04u) |= (1u << 6) | (1u << 7);
    GPIO_AFRL(GPIOB_BASE) = (GPIO_AFRL(GPIOB_BASE) & ~(0xFFu << 24)) | (0x66u << 24);
    I2C_CR1 = 0;
    I2C_TIMINGR = I2C_TIMING_400KHZ_16MHZ;
    I2C_CR1 = 1u; /* PE */
}
