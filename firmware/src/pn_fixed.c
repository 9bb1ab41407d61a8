/* pn_fixed.c: see pn_fixed.h. Signed shifts are avoided where C99 leaves them implementation-defined:
 * magnitudes are shifted as unsigned and the sign applied after. */
#include "pn_fixed.h"

#include "pn_port.h"

#define GAIN_BITS 30

pn_q_t pn_q_int(int32_t value)
{
    return (pn_q_t)value * PN_Q_ONE;
}

/* floor(a / 2^s) for a signed a, 0 <= s < 64, without shifting a negative number. */
static int64_t floor_shift(int64_t a, uint8_t s)
{
    uint64_t mag;
    uint64_t q;
    if (a >= 0) {
        return (int64_t)((uint64_t)a >> s);
    }
    mag = (uint64_t)(-(a + 1)) + 1u; /* |a| without overflow at INT64_MIN */
    q = mag >> s;
    if ((q << s) != mag) {
        q++;
    }
    return -(int64_t)q;
}

pn_q_t pn_q_ratio(int64_t num, int64_t den)
{
    uint64_t a = num < 0 ? (uint64_t)(-(num + 1)) + 1u : (uint64_t)num;
    uint64_t b = den < 0 ? (uint64_t)(-(den + 1)) + 1u : (uint64_t)den;
    uint64_t whole = a / b;
    uint64_t rest = a % b;
    uint64_t frac = 0;
    uint8_t i;
    uint64_t q;
    for (i = 0; i < 32u; i++) {
        /* rest < b < 2^63, so doubling it cannot overflow */
        rest <<= 1;
        frac <<= 1;
        if (rest >= b) {
            rest -= b;
            frac |= 1u;
        }
    }
    if (rest >= b - rest) {
        frac++;
    }
    q = (whole << 32) + frac;
    if (q > (uint64_t)INT64_MAX) {
        q = (uint64_t)INT64_MAX;
    }
    return ((num < 0) != (den < 0)) ? -(pn_q_t)q : (pn_q_t)q;
}

pn_q_t pn_q_add(pn_q_t a, pn_q_t b)
{
    if (b > 0 && a > PN_Q_MAX - b) {
        return PN_Q_MAX;
    }
    if (b < 0 && a < PN_Q_MIN - b) {
        return PN_Q_MIN;
    }
    return a + b;
}

pn_q_t pn_q_sub(pn_q_t a, pn_q_t b)
{
    return pn_q_add(a, b == INT64_MIN ? PN_Q_MAX : -b);
}

pn_q_t pn_q_mul(pn_gain_t g, pn_q_t x)
{
    /* x = hi * 2^32 + lo with lo unsigned; x * m = hi*m * 2^32 + lo*m, each product within 62 bits */
    int64_t hi = floor_shift(x, 32);
    uint32_t lo = (uint32_t)((uint64_t)x & 0xFFFFFFFFu);
    int64_t p1 = hi * (int64_t)g.m;
    int64_t p0 = (int64_t)lo * (int64_t)g.m;
    if (g.shift >= 32u) {
        uint8_t s1 = (uint8_t)(g.shift - 32u);
        int64_t q1 = floor_shift(p1, s1);
        int64_t r1 = p1 - (int64_t)((uint64_t)q1 << s1); /* 0 <= r1 < 2^s1 */
        return pn_q_add(q1, floor_shift((int64_t)((uint64_t)r1 << 32) + p0, g.shift));
    }
    {
        uint8_t up = (uint8_t)(32u - g.shift);
        int64_t limit = INT64_MAX >> up;
        int64_t high;
        if (p1 > limit) {
            return PN_Q_MAX;
        }
        if (p1 < -limit) {
            return PN_Q_MIN;
        }
        high = p1 < 0 ? -(int64_t)((uint64_t)(-p1) << up) : (int64_t)((uint64_t)p1 << up);
        return pn_q_add(high, floor_shift(p0, g.shift));
    }
}

pn_q_t pn_q_scale(pn_q_t x, int32_t k)
{
    if (k == 0 || x == 0) {
        return 0;
    }
    if ((x > 0 ? x : -x) > PN_Q_MAX / (k > 0 ? k : -k)) {
        return ((x > 0) == (k > 0)) ? PN_Q_MAX : PN_Q_MIN;
    }
    return x * k;
}

int32_t pn_q_round(pn_q_t x)
{
    const pn_q_t half = (pn_q_t)1 << 31;
    if (x >= 0) {
        return (int32_t)floor_shift(x + half, 32);
    }
    return -(int32_t)floor_shift(half - x, 32);
}

int32_t pn_q_floor(pn_q_t x)
{
    return (int32_t)floor_shift(x, 32);
}

int32_t pn_round_ratio(int32_t num, int32_t den)
{
    int32_t mag = num < 0 ? -num : num;
    int32_t q = (int32_t)((2 * (int64_t)mag + den) / (2 * (int64_t)den));
    return num < 0 ? -q : q;
}

/* 2^E / 10^k to 32 bits for k = 0..12, and E: raw * R[k] = (raw * 10^-k) * 2^E, so a decimal register
 * value becomes binary with one 32 x 32 multiply (relative error below 2^-31) instead of a division. */
static const uint32_t decimal_reciprocal[13] PN_FLASH = {
    0x80000000u, 0xCCCCCCCDu, 0xA3D70A3Du, 0x83126E98u, 0xD1B71759u, 0xA7C5AC47u, 0x8637BD06u,
    0xD6BF94D6u, 0xABCC7712u, 0x89705F41u, 0xDBE6FECFu, 0xAFEBFF0Cu, 0x8CBCCC09u,
};
static const uint8_t decimal_exponent[13] PN_FLASH = {31, 35, 38, 41, 45, 48, 51, 55, 58, 61, 65, 68, 71};

/* Bits needed for v: a byte at a time, then a bit (a 64-bit shift per bit is slow on an 8-bit core). */
static uint8_t bit_length(uint64_t v)
{
    uint32_t hi = (uint32_t)(v >> 32);
    uint32_t w = hi ? hi : (uint32_t)v;
    uint8_t n = hi ? 32u : 0u;
    while (w >= 0x100u) {
        w >>= 8;
        n = (uint8_t)(n + 8u);
    }
    while (w != 0u) {
        w >>= 1;
        n++;
    }
    return n;
}

/* The gain of magnitude p * 2^-e (p > 0), to GAIN_BITS significant bits, with the sign given. */
static pn_gain_t normalise(uint64_t p, int16_t e, uint8_t negative)
{
    pn_gain_t g;
    int16_t n;
    uint64_t m;
    g.m = 0;
    g.shift = 0;
    if (p == 0u) {
        return g;
    }
    n = (int16_t)(bit_length(p) - GAIN_BITS);
    if (e - n > 62) {
        n = (int16_t)(e - 62); /* a tiny value: keep what fits below 2^-62 */
    }
    if (n > 0) {
        m = (p + ((uint64_t)1 << (n - 1))) >> n;
        if (m >> GAIN_BITS) {
            m >>= 1;
            n++;
        }
    } else {
        m = p << -n;
    }
    if (e - n < 0) {
        /* 2^30 or more needs a negative shift; no register decodes to that (the largest gain, an
         * observer gain, is below 10^5), so it saturates rather than wraps */
        m = ((uint64_t)1 << GAIN_BITS) - 1u;
        n = e;
    }
    g.m = negative ? -(int32_t)m : (int32_t)m;
    g.shift = (uint8_t)(e - n);
    return g;
}

pn_gain_t pn_gain_decimal(int32_t raw, uint8_t decimals)
{
    uint32_t mag = raw < 0 ? (uint32_t)(-(raw + 1)) + 1u : (uint32_t)raw;
    uint64_t p = (uint64_t)mag * pn_flash_u32(&decimal_reciprocal[decimals]);
    return normalise(p, (int16_t)pn_flash_u8(&decimal_exponent[decimals]), (uint8_t)(raw < 0));
}

pn_gain_t pn_gain_product(pn_gain_t a, pn_gain_t b)
{
    int64_t p = (int64_t)a.m * b.m;
    uint64_t mag = p < 0 ? (uint64_t)(-p) : (uint64_t)p;
    return normalise(mag, (int16_t)(a.shift + b.shift), (uint8_t)(p < 0));
}

pn_gain_t pn_gain_difference(pn_gain_t a, pn_gain_t b)
{
    pn_gain_t minus_b = b;
    int16_t shift;
    int64_t va;
    int64_t vb;
    int64_t d;
    minus_b.m = -b.m;
    if (b.m == 0) {
        return a;
    }
    if (a.m == 0) {
        return minus_b;
    }
    /* mantissas are normalised, so a shift 32 finer means a term below the other's resolution */
    if (a.shift + 32 < b.shift) {
        return a;
    }
    if (b.shift + 32 < a.shift) {
        return minus_b;
    }
    shift = (int16_t)(a.shift > b.shift ? a.shift : b.shift);
    /* magnitudes below 2^30 moved up by at most 32 bits: below 2^62 */
    va = (int64_t)((uint64_t)(a.m < 0 ? -a.m : a.m) << (shift - a.shift));
    vb = (int64_t)((uint64_t)(b.m < 0 ? -b.m : b.m) << (shift - b.shift));
    d = (a.m < 0 ? -va : va) - (b.m < 0 ? -vb : vb);
    return normalise(d < 0 ? (uint64_t)(-d) : (uint64_t)d, shift, (uint8_t)(d < 0));
}
