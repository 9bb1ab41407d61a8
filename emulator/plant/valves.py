"""Valve timing: the open windows of the two on/off valves within one sample, and the flow weights.

Each valve's command is high for t_pulse = |pwm| / 255 * T_pwm at the start of every PWM period (+PWM
drives valve 1, -PWM valve 2). The valve opens t_on after its command rises (so a pulse of at most t_on
never opens a closed valve: the dead zone, 255 t_on / T_pwm counts) and closes t_off after the command
falls; a valve still open when its command rises again stays open. Open time per period:
t_pulse - t_on + t_off (clipped to the period).

The result of :func:`schedule` is a list of constant segments (duration, supply and exhaust weights of
both chambers). Switched mode: one segment per constant valve state (weights 0 or 1). Averaged mode:
one segment with the open fractions as weights.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

from protocol.constants import PWM_MAX

MIN_STEP_S: float = 1e-7
"""Shortest integration segment: valve windows shorter than this are merged into their neighbours."""


class Segment(NamedTuple):
    """A stretch of a sample with constant flow weights (fraction of time each path is connected)."""

    duration_s: float
    supply_1: float
    exhaust_1: float
    supply_2: float
    exhaust_2: float


def pulse_s(duty: int, period_s: float) -> float:
    """Command pulse length of a duty magnitude 0..255 in one PWM period."""
    return min(abs(duty), PWM_MAX) / PWM_MAX * period_s


def open_windows(
    pulse: float, carry_s: float, period_s: float, n_periods: int, t_on: float, t_off: float
) -> tuple[list[tuple[float, float]], float]:
    """Open intervals of one valve over ``n_periods`` PWM periods with command pulse ``pulse`` (s).

    ``carry_s`` > 0 means the valve is still open at the start, closing ``carry_s`` into it (left over
    from the previous sample). Returns the merged intervals (s from the sample start) and the carry into
    the next sample.
    """
    windows: list[tuple[float, float]] = []
    for p in range(n_periods):
        t0 = p * period_s
        if carry_s > 0.0:
            start = 0.0
            close = pulse + t_off if pulse > 0.0 else carry_s
        elif pulse > t_on:
            start = t_on
            close = pulse + t_off
        else:
            carry_s = 0.0
            continue
        end = min(close, period_s)
        carry_s = close - period_s if close > period_s else 0.0
        if end - start > MIN_STEP_S:
            a, b = t0 + start, t0 + end
            if windows and a - windows[-1][1] <= MIN_STEP_S:
                windows[-1] = (windows[-1][0], b)
            else:
                windows.append((a, b))
    return windows, carry_s


def _is_open(windows: list[tuple[float, float]], t: float) -> bool:
    return any(a <= t < b for a, b in windows)


def _weights(layout: str, open_1: float, open_2: float) -> tuple[float, float, float, float]:
    """Supply/exhaust weights of chambers 1 and 2 for valve open states (or fractions) open_1, open_2.

    '3/2': chamber i is on supply while valve i is open, on exhaust otherwise. '5/3' (closed centre):
    solenoid 1 connects chamber 1 to supply and chamber 2 to exhaust, solenoid 2 the reverse, neither
    blocks both chambers.
    """
    if layout == "3/2":
        return open_1, 1.0 - open_1, open_2, 1.0 - open_2
    return open_1, min(open_2, 1.0 - open_1), open_2, min(open_1, 1.0 - open_2)


def schedule(
    pwm: int,
    carry_1: float,
    carry_2: float,
    *,
    layout: str,
    mode: str,
    sample_s: float,
    period_s: float,
    t_on: float,
    t_off: float,
) -> tuple[list[Segment], float, float]:
    """The constant-weight segments of one sample at duty ``pwm`` and the valves' carries after it."""
    n_periods = round(sample_s / period_s)
    pulse_1 = pulse_s(pwm, period_s) if pwm > 0 else 0.0
    pulse_2 = pulse_s(pwm, period_s) if pwm < 0 else 0.0
    win_1, carry_1 = open_windows(pulse_1, carry_1, period_s, n_periods, t_on, t_off)
    win_2, carry_2 = open_windows(pulse_2, carry_2, period_s, n_periods, t_on, t_off)
    if mode == "averaged":
        f1 = sum(b - a for a, b in win_1) / sample_s
        f2 = sum(b - a for a, b in win_2) / sample_s
        return [Segment(sample_s, *_weights(layout, f1, f2))], carry_1, carry_2
    edges = sorted({0.0, sample_s, *(t for w in win_1 + win_2 for t in w)})
    segments: list[Segment] = []
    pending = 0.0  # slivers shorter than MIN_STEP_S join the next segment (or the last one)
    for a, b in itertools.pairwise(edges):
        if b - a <= MIN_STEP_S:
            pending += b - a
            continue
        mid = 0.5 * (a + b)
        w = _weights(layout, float(_is_open(win_1, mid)), float(_is_open(win_2, mid)))
        if segments and segments[-1][1:] == w:
            segments[-1] = Segment(segments[-1].duration_s + pending + (b - a), *w)
        else:
            segments.append(Segment(pending + (b - a), *w))
        pending = 0.0
    if pending:
        segments[-1] = Segment(segments[-1].duration_s + pending, *segments[-1][1:])
    return segments, carry_1, carry_2
