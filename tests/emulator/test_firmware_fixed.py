"""The firmware's fixed-point product: the fast path gives the 64-bit core's split product on every input."""

from __future__ import annotations

from hypothesis import assume, given
from hypothesis import strategies as st

from emulator.firmware.fixed import GAIN_BITS, Q_MAX, Q_MIN, _q_mul_split, q_add, q_mul

MANTISSA = st.integers(-(1 << GAIN_BITS) + 1, (1 << GAIN_BITS) - 1)
SHIFT = st.integers(0, 100)
# every q, with the saturation edges and the 2^62 border of the fast path drawn often
EDGES = (Q_MAX, Q_MIN, 0, 1, -1, 1 << 62, -(1 << 62), (1 << 62) - 1, 1 << 32, -(1 << 32))
Q = st.one_of(st.integers(Q_MIN, Q_MAX), st.sampled_from(EDGES), st.integers(-(1 << 40), 1 << 40))


@given(MANTISSA, SHIFT, Q)
def test_the_product_is_the_cores_split_product(m: int, shift: int, x: int) -> None:
    assert q_mul((m, shift), x) == _q_mul_split(m, shift, x)


@given(MANTISSA, SHIFT, Q)
def test_below_2_62_the_cores_product_is_the_floor(m: int, shift: int, x: int) -> None:
    exact = (m * x) >> shift
    assume(abs(exact) < 1 << 62)
    assert _q_mul_split(m, shift, x) == exact


@given(Q, Q)
def test_the_sum_saturates(a: int, b: int) -> None:
    assert q_add(a, b) == max(Q_MIN, min(Q_MAX, a + b))
