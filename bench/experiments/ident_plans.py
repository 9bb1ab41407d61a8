"""The plans of ``identify --model position``: the paper's excitation, a +-255 square wave with the rod free,
in bursts, its duty balanced so that the rod stays mid-stroke, the rod brought back (position PFC-O) between
bursts.

A pneumatic rod is an integrator whose extend and retract speeds differ (piston and rod side areas), so a
symmetric square wave at full duty walks into an end stop (docs/plant.md, 166 against 142 mm/s). Each period
here extends for T_e and retracts for ``retract_ratio`` x T_e (the time ratio of zero mean drift), so the rod
oscillates about its start. Two ways to run it:

- :func:`board_square_plan` (the default of ``identify --model position``): the board's own square-wave
  generator (excitation mode, EXC_KIND square) with SQUARE_PERIOD = T_e + T_r and SQUARE_HIGH_TICKS = T_e,
  so every switching instant is set by the board's tick, not by the host. One (T_e, T_r) per burst, drawn at
  random from ``half_period_s``: the period varies from burst to burst. The identification keeps the samples
  taken in excitation mode.
- :func:`balanced_square_plan` (the fallback, ``identify --excitation host``, for a board whose firmware has
  no SQUARE_HIGH_TICKS): the duty is written into PWM_OPEN_LOOP at the switching ticks (open-loop mode: the
  duty goes to the valves unmodified, as the generator's does), a fresh T_e for every period; exact only
  when the host's writes land at the tick it intends (lockstep on the emulator). The identification keeps
  the samples taken in open-loop mode.

Before either, :func:`pilot_square_plan` (a symmetric square wave on the same generator) measures the
retract ratio of the rod at hand (``bench.identify.pilot_rates``, run by ``bench.workflows.identification``).

Either way one segment per burst, and no regressor row spans two bursts. The random half periods are drawn
from a seeded generator on the host, so a second plan with another seed is a separate excitation with
different periods (the validation run).
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from bench.experiments import registers as reg
from bench.experiments.common import hold_position
from bench.experiments.plan import Plan, Record, Step, Write
from protocol.constants import PWM_MAX, TICK_PERIOD_S, ExcitationKind, Mode

PWM_OPEN_LOOP = "PWM_OPEN_LOOP"
"""The open-loop duty register (protocol register table)."""


def _ticks(seconds: float, name: str) -> int:
    ticks = round(seconds / TICK_PERIOD_S)
    if ticks < 1:
        raise ValueError(f"{name} = {seconds!r} s is shorter than one tick ({TICK_PERIOD_S} s)")
    return ticks


def balanced_half_periods(
    *, seed: int, periods: int, half_period_s: tuple[float, float], retract_ratio: float
) -> list[tuple[int, int]]:
    """``periods`` (extend, retract) tick counts: T_e uniform in ``half_period_s`` (numpy's
    ``default_rng(seed)``), T_r = ``retract_ratio`` T_e, both rounded to ticks (at least one)."""
    lo, hi = half_period_s
    if not 0.0 < lo <= hi:
        raise ValueError(f"half_period_s = {half_period_s!r}: need 0 < low <= high")
    if retract_ratio <= 0.0:
        raise ValueError(f"retract_ratio = {retract_ratio!r}: must be positive")
    if periods < 1:
        raise ValueError(f"periods = {periods}: need at least one period per burst")
    rng = np.random.default_rng(seed)
    out = []
    for t_e in rng.uniform(lo, hi, size=periods):
        out.append((max(1, round(t_e / TICK_PERIOD_S)), max(1, round(retract_ratio * t_e / TICK_PERIOD_S))))
    return out


def balanced_square_plan(
    *,
    start_mm: float,
    amplitude_pwm: int,
    half_period_s: tuple[float, float],
    retract_ratio: float,
    periods_per_burst: int,
    bursts: int,
    settle_s: float,
    seed: int,
    warmup_periods: int = 1,
    kind: str = "ident_balanced_square",
) -> Plan:
    """Hold start_mm for settle_s, a warm-up burst of ``warmup_periods`` periods and a hold (not
    recorded), then ``bursts`` times: ``periods_per_burst`` balanced square-wave periods (+amplitude for
    T_e, -amplitude for retract_ratio T_e, open loop), then hold start_mm for settle_s.

    The warm-up takes the first strokes after the board was prepared: out of chambers at their resting
    pressures the first full-duty stroke lunges (calibrate_plant.py drops one period for the same reason),
    and a model fitted with it drifts. Burst i uses the half periods of seed ``seed + i`` (the warm-up
    ``seed - 1``), so every burst is a different excitation. The record window spans every burst and the
    holds between them; the identification keeps the open-loop samples.
    """
    if bursts < 1:
        raise ValueError(f"bursts = {bursts}: need at least one")
    if not 0 < amplitude_pwm <= PWM_MAX:
        raise ValueError(f"amplitude_pwm = {amplitude_pwm}: must be 1..{PWM_MAX}")
    settle = _ticks(settle_s, "settle_s")
    hold = {reg.POSITION_SETPOINT: start_mm, reg.MODE: int(Mode.POSITION)}
    steps: list[Step] = list(hold_position(0, start_mm))
    tick = settle
    record_start = settle
    for i in range(-1 if warmup_periods > 0 else 0, bursts):
        halves = balanced_half_periods(
            seed=seed + i,
            periods=warmup_periods if i < 0 else periods_per_burst,
            half_period_s=half_period_s,
            retract_ratio=retract_ratio,
        )
        for j, (n_ext, n_ret) in enumerate(halves):
            label = f"warm-up period {j + 1}" if i < 0 else f"burst {i + 1} period {j + 1}"
            steps.append(Write(tick, {PWM_OPEN_LOOP: amplitude_pwm, reg.MODE: int(Mode.OPEN_LOOP)}, label))
            steps.append(Write(tick + n_ext, {PWM_OPEN_LOOP: -amplitude_pwm}, label))
            tick += n_ext + n_ret
        steps.append(Write(tick, hold, "back to the start position"))
        tick += settle
        if i < 0:
            record_start = tick - settle // 2  # the record opens while the rod rests at start_mm
    params = _burst_params(
        start_mm,
        amplitude_pwm,
        half_period_s,
        retract_ratio,
        periods_per_burst,
        bursts,
        settle_s,
        seed,
        warmup_periods,
    )
    record = Record(record_start, tick - settle - record_start)
    return Plan(kind, tuple(steps), record, MappingProxyType(params))


def board_square_plan(
    *,
    start_mm: float,
    amplitude_pwm: int,
    half_period_s: tuple[float, float],
    retract_ratio: float,
    periods_per_burst: int,
    bursts: int,
    settle_s: float,
    seed: int,
    warmup_periods: int = 1,
    kind: str = "ident_board_square",
) -> Plan:
    """Hold start_mm for settle_s, a warm-up burst of ``warmup_periods`` periods and a hold (not recorded),
    then ``bursts`` times: ``periods_per_burst`` periods of the board's square wave (excitation mode,
    +amplitude for T_e = SQUARE_HIGH_TICKS ticks, -amplitude for T_r = retract_ratio T_e, SQUARE_PERIOD =
    T_e + T_r), then hold start_mm for settle_s.

    The generator starts at phase 0 (high) on the tick excitation mode is entered and reads its registers
    there, so they are written with the MODE of each burst. (T_e, T_r) of the warm-up and of burst i are the
    first and the (i+1)-th of :func:`balanced_half_periods` with ``seed`` (one draw per burst, so the period
    varies from burst to burst). The record window spans every burst and the holds between them; the
    identification keeps the excitation-mode samples.
    """
    if bursts < 1:
        raise ValueError(f"bursts = {bursts}: need at least one")
    if not 0 < amplitude_pwm <= PWM_MAX:
        raise ValueError(f"amplitude_pwm = {amplitude_pwm}: must be 1..{PWM_MAX}")
    settle = _ticks(settle_s, "settle_s")
    warm = warmup_periods > 0
    halves = balanced_half_periods(
        seed=seed, periods=bursts + int(warm), half_period_s=half_period_s, retract_ratio=retract_ratio
    )
    hold = {reg.POSITION_SETPOINT: start_mm, reg.MODE: int(Mode.POSITION)}
    steps: list[Step] = list(hold_position(0, start_mm))
    tick = settle
    record_start = settle
    for i, (n_ext, n_ret) in enumerate(halves):
        warm_up = warm and i == 0
        periods = warmup_periods if warm_up else periods_per_burst
        label = "warm-up" if warm_up else f"burst {i + int(not warm)}"
        excite = {
            reg.EXC_KIND: int(ExcitationKind.SQUARE),
            reg.SQUARE_PERIOD: n_ext + n_ret,
            reg.SQUARE_HIGH_TICKS: n_ext,
            reg.SQUARE_AMPLITUDE: amplitude_pwm,
            reg.SQUARE_OFFSET: 0,
            reg.MODE: int(Mode.EXCITATION),
        }
        steps.append(Write(tick, excite, f"{label}: {periods} periods of {n_ext} + {n_ret} ticks"))
        tick += periods * (n_ext + n_ret)
        steps.append(Write(tick, hold, "back to the start position"))
        tick += settle
        if warm_up:
            record_start = tick - settle // 2  # the record opens while the rod rests at start_mm
    params = _burst_params(
        start_mm,
        amplitude_pwm,
        half_period_s,
        retract_ratio,
        periods_per_burst,
        bursts,
        settle_s,
        seed,
        warmup_periods,
    )
    record = Record(record_start, tick - settle - record_start)
    return Plan(kind, tuple(steps), record, MappingProxyType(params))


def pilot_square_plan(
    *,
    start_mm: float,
    amplitude_pwm: int,
    half_period_s: float,
    periods: int,
    settle_s: float,
    on_board: bool = True,
    kind: str = "ident_pilot",
) -> Plan:
    """The pilot run: hold start_mm for settle_s, ``periods`` periods of a symmetric square wave (+amplitude
    for half_period_s, -amplitude for as long), then hold start_mm for settle_s. On the board's generator
    (:func:`board_square_plan`, excitation mode) or, with ``on_board`` false, written by the host
    (:func:`balanced_square_plan`, open-loop mode): the same timing as the excitation it measures for.
    No warm-up: the pilot's rates and lags are medians over its half periods."""
    if periods < 1:
        raise ValueError(f"periods = {periods}: the pilot needs at least one period")
    build = board_square_plan if on_board else balanced_square_plan
    return build(
        start_mm=start_mm,
        amplitude_pwm=amplitude_pwm,
        half_period_s=(half_period_s, half_period_s),
        retract_ratio=1.0,
        periods_per_burst=periods,
        bursts=1,
        settle_s=settle_s,
        seed=0,
        warmup_periods=0,
        kind=kind,
    )


def _burst_params(
    start_mm: float,
    amplitude_pwm: int,
    half_period_s: tuple[float, float],
    retract_ratio: float,
    periods_per_burst: int,
    bursts: int,
    settle_s: float,
    seed: int,
    warmup_periods: int,
) -> dict[str, object]:
    """The parameters a burst plan records with its results (the same for the host- and board-timed waves)."""
    return {
        "start_mm": start_mm,
        "amplitude_pwm": amplitude_pwm,
        "half_period_s": list(half_period_s),
        "retract_ratio": retract_ratio,
        "periods_per_burst": periods_per_burst,
        "bursts": bursts,
        "settle_s": settle_s,
        "seed": seed,
        "warmup_periods": warmup_periods,
    }
