/* pn_fixed.h: the fixed-point arithmetic of the control firmware, for cores without an FPU.
 *
 * Q32 (pn_q_t): an engineering value (PWM counts, mm, N) as int64_t times 2^32. Range +-2^31 of the unit,
 * resolution 2^-32 (2.3e-10): the PFC states of a near-integrating model (a position model's A(1) is
 * 3e-4, so its rest state under 255 PWM is 850,000) keep about 40 significant bits.
 *
 * Gains (pn_gain_t): a mantissa |m| < 2^30 and a shift, value = m * 2^-shift, normalised when a register
 * is decoded (never per tick) from the register's exact decimal value (raw * 10^-k), so every gain keeps 30
 * significant bits whatever its magnitude (a model's b ~ 1e-3 and an observer gain ~ 1e3 alike).
 *
 * A product gain * Q32 is formed exactly in 96 bits and floored to Q32 (error < 2^-32 of the unit); sums
 * saturate at the range instead of wrapping. Against the Python firmware's doubles (53 bits) the C values
 * differ by a few units of 2^-32 per operation; docs/firmware.md gives the bounds. */
#ifndef PN_FIXED_H
#define PN_FIXED_H

#include <stdint.h>

typedef int64_t pn_q_t;

#define PN_Q_ONE ((pn_q_t)1 << 32)
#define PN_Q_MAX INT64_MAX
#define PN_Q_MIN (-INT64_MAX)

typedef struct {
    int32_t m;
    uint8_t shift;
} pn_gain_t;

/* Q32 of an integer. */
pn_q_t pn_q_int(int32_t value);
/* Q32 of num / den, rounded to nearest (den != 0; |num / den| < 2^31). */
pn_q_t pn_q_ratio(int64_t num, int64_t den);
/* a + b, a - b, saturating. */
pn_q_t pn_q_add(pn_q_t a, pn_q_t b);
pn_q_t pn_q_sub(pn_q_t a, pn_q_t b);
/* g * x. */
pn_q_t pn_q_mul(pn_gain_t g, pn_q_t x);
/* x * k for a small integer k, saturating. */
pn_q_t pn_q_scale(pn_q_t x, int32_t k);
/* Nearest integer, halves away from zero (as the Python firmware's round_pwm). */
int32_t pn_q_round(pn_q_t x);
/* Largest integer <= x. */
int32_t pn_q_floor(pn_q_t x);
/* Integer round of num / den, halves away from zero (den > 0). */
int32_t pn_round_ratio(int32_t num, int32_t den);

/* The gain raw * 10^-decimals (decimals 0..12), to 30 significant bits. */
pn_gain_t pn_gain_decimal(int32_t raw, uint8_t decimals);
/* a * b and a - b as gains, to 30 significant bits. */
pn_gain_t pn_gain_product(pn_gain_t a, pn_gain_t b);
pn_gain_t pn_gain_difference(pn_gain_t a, pn_gain_t b);

#endif /* PN_FIXED_H */
