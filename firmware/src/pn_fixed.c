/* pn_fixed.c: see pn_fixed.h. Signed shifts are avoided where C99 leaves them implementation-defined:
 * magnitudes are shifted as unsigned and the sign applied after. */
#include "pn_fixed.h"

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

/* m * 2^-shift with |m| < 2^30 from a value given as a/b (a, b > 0) and its sign. */
static pn_gain_t normalise(uint64_t a, uint64_t b, uint8_t negative)
{
    pn_gain_t g;
    uint64_t m;
    uint64_t rest;
    uint8_t shift = 0;
    g.m = 0;
    g.shift = 0;
    if (a == 0u) {
        return g;
    }
    m = a / b;
    rest = a % b;
    if (m >= ((uint64_t)1 << GAIN_BITS)) {
        /* 2^30 or more needs a negative shift; no register decodes to that (the largest gain, an
         * observer gain, is below 10^5), so it saturates rather than wraps */
        m = ((uint64_t)1 << GAIN_BITS) - 1u;
        rest = 0;
    } else {
        /* long division one bit at a time: rest < b <= 10^18, so doubling it stays within 64 bits */
        while (m < ((uint64_t)1 << (GAIN_BITS - 1)) && shift < 62u) {
            rest <<= 1;
            m <<= 1;
            if (rest >= b) {
                rest -= b;
                m |= 1u;
            }
            shift++;
        }
    }
    if (rest != 0u && rest >= b - rest && m + 1u < ((uint64_t)1 << GAIN_BITS)) {
        m++;
    }
    g.m = negative ? -(int32_t)m : (int32_t)m;
    g.shift = shift;
    return g;
}

pn_gain_t pn_gain_decimal(int64_t num, uint8_t decimals)
{
    uint64_t den = 1;
    uint8_t i;
    for (i = 0; i < decimals; i++) {
        den *= 10u;
    }
    return normalise(num < 0 ? (uint64_t)(-(num + 1)) + 1u : (uint64_t)num, den, (uint8_t)(num < 0));
}

pn_gain_t pn_gain_from_q(pn_q_t x)
{
    return normalise(x < 0 ? (uint64_t)(-(x + 1)) + 1u : (uint64_t)x, (uint64_t)1 << 32, (uint8_t)(x < 0));
}
