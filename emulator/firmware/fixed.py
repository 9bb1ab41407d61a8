"""The firmware's fixed-point arithmetic, as a core without an FPU computes it: exact integers throughout.

Q32 (a "q"): an engineering value (PWM counts, encoder counts, 1e-4 N) as an integer times 2^32, saturating
at +-(2^63 - 1) instead of wrapping. A gain is a pair (mantissa m with |m| < 2^30, shift s), value
m * 2^-s, decoded once per accepted write from the register's exact decimal value raw * 10^-k to 30
significant bits. A product gain * q is floor(m q / 2^s), exactly.

These functions define the arithmetic of both firmwares: the C99 core (``firmware/src/pn_fixed.c``) performs
the same integer operations, so the two compute the same bits on every tick, on the host and on an 8-bit
core alike (docs/firmware.md, "Equivalence"). The controller's decisions (rounding a command to a whole PWM
count, the dither's carried residual) then never depend on which firmware runs. Floating point, whose
results differ from these in the last bits, would let the force loop's dither residual, which sums the
commands over time, drift apart until a rounding flips.
"""

from __future__ import annotations

from typing import Final

INT64_MAX: Final = (1 << 63) - 1
Q_MAX: Final = INT64_MAX
Q_MIN: Final = -INT64_MAX
_U64: Final = (1 << 64) - 1
_HALF: Final = 1 << 31
# A product below this in magnitude is one no step of the core's split product saturates (_q_mul_split)
_FAST_PRODUCT: Final = 1 << 62
GAIN_BITS: Final = 30

Gain = tuple[int, int]
"""(mantissa, shift): the value mantissa * 2^-shift."""

ZERO_GAIN: Final[Gain] = (0, 0)

# 2^E / 10^k to 32 bits for k = 0..12, and E: raw * R[k] = (raw * 10^-k) * 2^E (pn_fixed.c)
_DECIMAL_RECIPROCAL: Final = (
    0x80000000, 0xCCCCCCCD, 0xA3D70A3D, 0x83126E98, 0xD1B71759, 0xA7C5AC47, 0x8637BD06,
    0xD6BF94D6, 0xABCC7712, 0x89705F41, 0xDBE6FECF, 0xAFEBFF0C, 0x8CBCCC09,
)  # fmt: skip
_DECIMAL_EXPONENT: Final = (31, 35, 38, 41, 45, 48, 51, 55, 58, 61, 65, 68, 71)


def q_int(value: int) -> int:
    """The q of an integer."""
    return value << 32


def q_ratio(num: int, den: int) -> int:
    """The q of num / den, rounded to nearest (halves up in magnitude); den != 0, |num / den| < 2^31."""
    a, b = abs(num), abs(den)
    whole, rest = divmod(a, b)
    frac, rest = divmod(rest << 32, b)
    if rest >= b - rest:
        frac += 1
    q = ((whole << 32) + frac) & _U64
    if q > INT64_MAX:
        q = INT64_MAX
    return -q if (num < 0) != (den < 0) else q


def q_add(a: int, b: int) -> int:
    """a + b, saturating at +-Q_MAX."""
    s = a + b
    if s > Q_MAX and b > 0:
        return Q_MAX
    if s < Q_MIN and b < 0:
        return Q_MIN
    return s


def q_sub(a: int, b: int) -> int:
    """a - b, saturating."""
    return q_add(a, Q_MAX if b == -(1 << 63) else -b)


def q_mul(gain: Gain, x: int) -> int:
    """gain * x: floor(m x / 2^s), saturating where the 64-bit core saturates."""
    m, shift = gain
    r = (m * x) >> shift
    if -_FAST_PRODUCT < r < _FAST_PRODUCT:
        return r
    return _q_mul_split(m, shift, x)


def _q_mul_split(m: int, shift: int, x: int) -> int:
    """gain * x by the 64-bit core's own steps (pn_fixed.c): x split in 32-bit halves, each product of
    the mantissa shifted apart, saturating where a partial product leaves 64 bits. Below 2^62 in
    magnitude no step saturates and the result is floor(m x / 2^s) exactly: q_mul's fast path."""
    hi = x >> 32
    lo = x & 0xFFFF_FFFF
    p1 = hi * m
    p0 = lo * m
    if shift >= 32:
        s1 = shift - 32
        q1 = p1 >> s1
        r1 = p1 - (q1 << s1)
        return q_add(q1, ((r1 << 32) + p0) >> shift)
    up = 32 - shift
    limit = INT64_MAX >> up
    if p1 > limit:
        return Q_MAX
    if p1 < -limit:
        return Q_MIN
    return q_add(p1 << up, p0 >> shift)


def q_round(x: int) -> int:
    """Nearest integer of a q, halves away from zero (as the firmware rounds every duty)."""
    if x >= 0:
        return (x + _HALF) >> 32
    return -((_HALF - x) >> 32)


def _normalise(p: int, e: int, negative: bool) -> Gain:
    """The gain of magnitude p * 2^-e (p >= 0) to GAIN_BITS significant bits, with the sign given."""
    if p == 0:
        return ZERO_GAIN
    n = p.bit_length() - GAIN_BITS
    if e - n > 62:
        n = e - 62  # a tiny value: keep what fits below 2^-62
    if n > 0:
        m = (p + (1 << (n - 1))) >> n
        if m >> GAIN_BITS:
            m >>= 1
            n += 1
    else:
        m = p << -n
    if e - n < 0:  # 2^30 or more: saturates (no register decodes to that)
        m = (1 << GAIN_BITS) - 1
        n = e
    return (-m if negative else m), e - n


def gain_decimal(raw: int, decimals: int) -> Gain:
    """The gain raw * 10^-decimals (decimals 0..12), to 30 significant bits."""
    p = abs(raw) * _DECIMAL_RECIPROCAL[decimals]
    return _normalise(p, _DECIMAL_EXPONENT[decimals], raw < 0)


def gain_product(a: Gain, b: Gain) -> Gain:
    """a * b to 30 significant bits."""
    p = a[0] * b[0]
    return _normalise(abs(p), a[1] + b[1], p < 0)


def gain_difference(a: Gain, b: Gain) -> Gain:
    """a - b to 30 significant bits."""
    if b[0] == 0:
        return a
    minus_b = (-b[0], b[1])
    if a[0] == 0:
        return minus_b
    # mantissas are normalised: a term 32 bits finer is below the other's resolution
    if a[1] + 32 < b[1]:
        return a
    if b[1] + 32 < a[1]:
        return minus_b
    shift = max(a[1], b[1])
    d = a[0] * (1 << (shift - a[1])) - b[0] * (1 << (shift - b[1]))
    return _normalise(abs(d), shift, d < 0)
