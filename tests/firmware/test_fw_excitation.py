"""The board's PRBS and square-wave generators: maximal period, reproducibility, exact tick timing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import max_len_seq

from emulator.firmware.excitation import PRBS_TAPS, PrbsGenerator, SquareGenerator, prbs_seed_valid


def _bits(seed: int, nbits: int, count: int) -> list[int]:
    gen = PrbsGenerator(seed, nbits, 1, 1, 0)
    return [gen.next_bit() for _ in range(count)]


@pytest.mark.parametrize("nbits", sorted(PRBS_TAPS))
def test_prbs_has_the_maximal_period_and_balance(nbits: int) -> None:
    period = (1 << nbits) - 1
    bits = _bits(1, nbits, 2 * period)
    assert bits[:period] == bits[period:]
    # no shorter period divides it
    for p in range(1, period):
        if period % p == 0:
            assert bits[:p] != bits[p : 2 * p]
    assert sum(bits[:period]) == 1 << (nbits - 1)  # an m-sequence has one more 1 than 0s


@pytest.mark.parametrize("nbits", [2, 5, 8, 11, 16])
def test_prbs_equals_scipy_max_len_seq_for_the_same_recurrence(nbits: int) -> None:
    """scipy's circular-buffer LFSR with the reciprocal taps realises the same recurrence
    s[i+n] = XOR_t s[i+n-t]; started from the seed's bits it must give the same sequence."""
    seed = 0x5A5A & ((1 << nbits) - 1) or 1
    period = (1 << nbits) - 1
    taps = [nbits - t for t in PRBS_TAPS[nbits][1:]]
    state = np.array([(seed >> j) & 1 for j in range(nbits)], dtype=np.int8)
    reference, _ = max_len_seq(nbits, state=state, length=period, taps=taps)
    assert _bits(seed, nbits, period) == reference.tolist()


@settings(max_examples=40, deadline=None)
@given(nbits=st.integers(2, 12), seed=st.integers(1, 0xFFFF))
def test_any_seed_is_a_cyclic_shift_and_reproducible(nbits: int, seed: int) -> None:
    if not prbs_seed_valid(seed, nbits):
        with pytest.raises(ValueError, match="PRBS_SEED"):
            PrbsGenerator(seed, nbits, 1, 10, 0)
        return
    period = (1 << nbits) - 1
    base = _bits(1, nbits, period)
    seq = _bits(seed, nbits, period)
    assert seq == _bits(seed, nbits, period)
    doubled = base + base
    assert any(doubled[k : k + period] == seq for k in range(period))


def test_prbs_hold_amplitude_offset_and_timing() -> None:
    hold, amp, off = 3, 40, 62
    gen = PrbsGenerator(0xACE1, 9, hold, amp, off)
    pwm = [gen.next_pwm() for _ in range(hold * 100)]
    bits = _bits(0xACE1, 9, 100)
    assert pwm == [off + amp if b else off - amp for b in bits for _ in range(hold)]


def test_prbs_refuses_a_bad_length_or_hold() -> None:
    with pytest.raises(ValueError, match="PRBS_BITS"):
        PrbsGenerator(1, 17, 1, 1, 0)
    with pytest.raises(ValueError, match="PRBS_HOLD"):
        PrbsGenerator(1, 8, 0, 1, 0)


@pytest.mark.parametrize("period", [2, 3, 7, 100, 101])
def test_square_period_is_exact(period: int) -> None:
    gen = SquareGenerator(period, 50, 10)
    pwm = np.array([gen.next_pwm() for _ in range(period * 7)])
    high = pwm == 60
    assert set(pwm.tolist()) == {60, -40}
    # rising edges exactly every `period` ticks, starting high at tick 0
    rising = np.flatnonzero(high[1:] & ~high[:-1]) + 1
    assert rising.tolist() == list(range(period, period * 7, period))
    assert high[0]
    assert int(high[:period].sum()) == period - period // 2


def test_square_refuses_a_period_below_two() -> None:
    with pytest.raises(ValueError, match="SQUARE_PERIOD"):
        SquareGenerator(1, 50, 0)
