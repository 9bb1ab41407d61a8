/* pn_port.h: the few compiler and target differences the portable firmware has to know about.
 *
 * Constant tables live in flash. On a Harvard-architecture AVR a plain `const` array would be copied to
 * SRAM at start-up (the register tables alone would take more than half of an ATmega328P's 2 KB), so
 * there they are placed with PROGMEM and read back with the pgm_read_* instructions. Every other target
 * (host, Cortex-M) reads flash like RAM. */
#ifndef PN_PORT_H
#define PN_PORT_H

#include <stddef.h>
#include <stdint.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define PN_FLASH PROGMEM
#define pn_flash_u8(p) pgm_read_byte(p)
#define pn_flash_u16(p) pgm_read_word(p)
#define pn_flash_u32(p) pgm_read_dword(p)
#else
#define PN_FLASH
#define pn_flash_u8(p) (*(const uint8_t *)(p))
#define pn_flash_u16(p) (*(const uint16_t *)(p))
#define pn_flash_u32(p) (*(const uint32_t *)(p))
#endif

/* C99 has no _Static_assert; a negative array size fails the build with the condition's name. */
#define PN_STATIC_ASSERT(cond, name) typedef char pn_static_assert_##name[(cond) ? 1 : -1]

#endif /* PN_PORT_H */
