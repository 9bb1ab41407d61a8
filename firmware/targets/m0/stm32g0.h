/* stm32g0.h: the STM32G031 registers this target uses, at the addresses and bit positions of RM0444 (no
 * vendor header is installed here; these few are written out so that each one can be checked against the
 * manual's register map). */
#ifndef STM32G0_H
#define STM32G0_H

#include <stdint.h>

#define REG32(address) (*(volatile uint32_t *)(address))

/* RCC (RM0444 5.4) */
#define RCC_BASE 0x40021000u
#define RCC_IOPENR REG32(RCC_BASE + 0x34u)   /* bit 0 GPIOA, 1 GPIOB */
#define RCC_APBENR1 REG32(RCC_BASE + 0x3Cu)  /* bit 0 TIM2, 1 TIM3, 17 USART2, 21 I2C1 */
#define RCC_APBENR2 REG32(RCC_BASE + 0x40u)  /* bit 12 SPI1 */

/* GPIO (RM0444 7.4), on the IOPORT bus */
#define GPIOA_BASE 0x50000000u
#define GPIOB_BASE 0x50000400u
#define GPIO_MODER(port) REG32((port) + 0x00u)   /* 2 bits a pin: 00 input, 01 output, 10 alternate */
#define GPIO_PUPDR(port) REG32((port) + 0x0Cu)   /* 2 bits a pin: 01 pull-up */
#define GPIO_IDR(port) REG32((port) + 0x10u)
#define GPIO_BSRR(port) REG32((port) + 0x18u)    /* bits 0-15 set, 16-31 reset */
#define GPIO_AFRL(port) REG32((port) + 0x20u)    /* 4 bits a pin, pins 0-7 */
#define GPIO_AFRH(port) REG32((port) + 0x24u)    /* pins 8-15 */

/* General-purpose timers TIM2 (32-bit) and TIM3 (RM0444 22.4) */
#define TIM2_BASE 0x40000000u
#define TIM3_BASE 0x40000400u
#define TIM_CR1(t) REG32((t) + 0x00u)    /* bit 0 CEN, 7 ARPE */
#define TIM_SMCR(t) REG32((t) + 0x08u)   /* bits 0-2 SMS: 011 encoder mode 3 */
#define TIM_EGR(t) REG32((t) + 0x14u)    /* bit 0 UG */
#define TIM_CCMR1(t) REG32((t) + 0x18u)  /* CC1S 0-1, OC1PE 3, OC1M 4-6; CC2S 8-9, OC2PE 11, OC2M 12-14 */
#define TIM_CCER(t) REG32((t) + 0x20u)   /* bit 0 CC1E, 4 CC2E */
#define TIM_CNT(t) REG32((t) + 0x24u)
#define TIM_PSC(t) REG32((t) + 0x28u)
#define TIM_ARR(t) REG32((t) + 0x2Cu)
#define TIM_CCR1(t) REG32((t) + 0x34u)
#define TIM_CCR2(t) REG32((t) + 0x38u)

/* SPI1 (RM0444 32.7) */
#define SPI1_BASE 0x40013000u
#define SPI_CR1 REG32(SPI1_BASE + 0x00u) /* 2 MSTR, 3-5 BR, 6 SPE, 8 SSI, 9 SSM */
#define SPI_CR2 REG32(SPI1_BASE + 0x04u) /* 8-11 DS (0111: 8 bits), 12 FRXTH */
#define SPI_SR REG32(SPI1_BASE + 0x08u)  /* 0 RXNE, 1 TXE, 7 BSY */
#define SPI_DR8 (*(volatile uint8_t *)(SPI1_BASE + 0x0Cu))

/* I2C1 (RM0444 30.7) */
#define I2C1_BASE 0x40005400u
#define I2C_CR1 REG32(I2C1_BASE + 0x00u)     /* 0 PE, 1 TXIE, 2 RXIE, 3 ADDRIE, 4 NACKIE, 5 STOPIE, 19 GCEN */
#define I2C_CR2 REG32(I2C1_BASE + 0x04u)     /* 0-9 SADD, 10 RD_WRN, 13 START, 14 STOP, 16-23 NBYTES, 24 RELOAD */
#define I2C_OAR1 REG32(I2C1_BASE + 0x08u)    /* 1-7 the 7-bit address, 15 OA1EN */
#define I2C_TIMINGR REG32(I2C1_BASE + 0x10u)
#define I2C_ISR REG32(I2C1_BASE + 0x18u)     /* 0 TXE, 1 TXIS, 2 RXNE, 3 ADDR, 4 NACKF, 5 STOPF, 6 TC, 7 TCR,
                                              * 8 BERR, 9 ARLO, 15 BUSY, 16 DIR, 17-23 ADDCODE */
#define I2C_ICR REG32(I2C1_BASE + 0x1Cu)     /* 3 ADDRCF, 4 NACKCF, 5 STOPCF, 8 BERRCF, 9 ARLOCF, 10 OVRCF */
#define I2C_RXDR REG32(I2C1_BASE + 0x24u)
#define I2C_TXDR REG32(I2C1_BASE + 0x28u)
#define I2C_TIMING_400KHZ_16MHZ 0x00320309u  /* RM0444 table "timing settings, fI2CCLK = 16 MHz", fast mode */

/* USART2 (RM0444 33.8) */
#define USART2_BASE 0x40004400u
#define USART_CR1 REG32(USART2_BASE + 0x00u) /* 0 UE, 2 RE, 3 TE, 5 RXNEIE, 7 TXEIE */
#define USART_BRR REG32(USART2_BASE + 0x0Cu)
#define USART_ISR REG32(USART2_BASE + 0x1Cu) /* 3 ORE, 5 RXNE, 7 TXE */
#define USART_ICR REG32(USART2_BASE + 0x20u) /* 3 ORECF */
#define USART_RDR REG32(USART2_BASE + 0x24u)
#define USART_TDR REG32(USART2_BASE + 0x28u)

/* IWDG (RM0444 25.4) */
#define IWDG_BASE 0x40003000u
#define IWDG_KR REG32(IWDG_BASE + 0x00u)
#define IWDG_PR REG32(IWDG_BASE + 0x04u)
#define IWDG_RLR REG32(IWDG_BASE + 0x08u)
#define IWDG_SR REG32(IWDG_BASE + 0x0Cu)

/* FLASH (RM0444 3.7) */
#define FLASH_BASE_REG 0x40022000u
#define FLASH_KEYR REG32(FLASH_BASE_REG + 0x08u)
#define FLASH_SR REG32(FLASH_BASE_REG + 0x10u) /* 0 EOP, 1 OPERR, 3 PROGERR, 4 WRPERR, 5 PGAERR, 6 SIZERR,
                                                * 7 PGSERR, 8 MISSERR, 9 FASTERR, 16 BSY1 */
#define FLASH_CR REG32(FLASH_BASE_REG + 0x14u) /* 0 PG, 1 PER, 3-9 PNB, 16 STRT, 31 LOCK */
#define FLASH_SR_ERRORS 0x03FAu

/* Cortex-M0+ core (ARMv6-M architecture reference manual) */
#define SYST_CSR REG32(0xE000E010u) /* 0 ENABLE, 1 TICKINT, 2 CLKSOURCE (core clock) */
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define NVIC_ISER REG32(0xE000E100u)
#define IRQ_I2C1 23u
#define IRQ_USART2 28u

#endif /* STM32G0_H */
