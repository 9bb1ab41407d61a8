"""The plans of ``identify --model position``: the paper's excitation, a +-255 square wave with the rod free,
in bursts, its duty balanced so that the rod stays mid-stroke, the rod brought back (position PFC-O) between
bursts.

A pneumatic rod is an integrator whose extend and retract speeds and reversal lags differ (piston and rod
side areas, the chamber that must bleed before the rod reverses), so a symmetric square wave at full duty
walks into an end stop (the default plant extends at 156 mm/s, retracts at 138 mm/s, 182 ms after the
reversal against 65 ms). Each period here extends for T_e and retracts for ``retract_ratio`` x T_e (the
time ratio of zero mean drift), so the rod oscillates about its start. Every burst opens with a few short
pulses that pressurise the chambers (:func:`pressurise_ticks`): with 3/2 valves the hold before it vents
both, and out of vented chambers a full-duty stroke lunges. Two ways to run it:

- :func:`board_square_plan` (the default of ``identify --model position``): the board's own square-wave
  generator (excitation mode, EXC_KIND square) with SQUARE_PERIOD = T_e + T_r and SQUARE_HIGH_TICKS = T_e,
  so every switching instant is set by the board's tick, not by the host. One (T_e, T_r) per burst, drawn at
  random from ``half_period_s``: the period varies from burst to burst. The identification keeps the samples
  taken in excitation mode (the pressurising pulses are written in open-loop mode).
- :func:`balanced_square_plan` (the fallback, ``identify --excitation host``, for a board whose firmware has
  no SQUARE_HIGH_TICKS): the duty is written into PWM_OPEN_LOOP at the switching ticks (open-loop mode: the
  duty goes to the valves unmodified, as the generator's does), a fresh T_e for every period; exact only
  when the host's writes land at the tick it intends (lockstep on the emulator). The identification keeps
  the samples taken in open-loop mode after the pressurising pulses that open each stretch of them.

Before either, :func:`pilot_square_plan` (a few periods of the same square wave on the same generator, at a
guessed ratio) measures the retract ratio of the rod at hand (``bench.identify.pilot_rates``, run by
``bench.workflows.identification``).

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


def pressurise_ticks(pressurise_periods: int, pressurise_half_s: float) -> int:
    """Ticks of the pulses that pressurise the chambers before a burst: ``pressurise_periods`` periods of
    two ``pressurise_half_s`` halves (0 without them)."""
    if pressurise_periods < 0:
        raise ValueError(f"pressurise_periods = {pressurise_periods}: must be 0 or more")
    if pressurise_periods == 0:
        return 0
    return 2 * pressurise_periods * _ticks(pressurise_half_s, "pressurise_half_s")


def _pressurise(tick: int, amplitude_pwm: int, periods: int, half_s: float, label: str) -> list[Step]:
    """The pressurising pulses of one burst from ``tick``: ``periods`` periods of +amplitude for half_s then
    -amplitude as long, written into PWM_OPEN_LOOP (open-loop mode), ending on a retraction.

    Out of vented chambers (3/2 valves vent both while the rod is held) a full-duty stroke lunges until the
    rod has compressed the exhausting chamber enough for its meter-out exhaust to hold it; pulses this
    short end before the rod gets going and leave the rod-side chamber near supply pressure and the cap
    side well above the atmosphere, so the burst's first extension starts against back-pressure like every
    later one."""
    half = _ticks(half_s, "pressurise_half_s") if periods else 0
    steps: list[Step] = []
    for j in range(periods):
        at = tick + 2 * half * j
        name = f"{label}: pressurising pulse {j + 1}"
        steps.append(Write(at, {PWM_OPEN_LOOP: amplitude_pwm, reg.MODE: int(Mode.OPEN_LOOP)}, name))
        steps.append(Write(at + half, {PWM_OPEN_LOOP: -amplitude_pwm}, name))
    return steps


def _check_burst_args(bursts: int, amplitude_pwm: int) -> None:
    if bursts < 1:
        raise ValueError(f"bursts = {bursts}: need at least one")
    if not 0 < amplitude_pwm <= PWM_MAX:
        raise ValueError(f"amplitude_pwm = {amplitude_pwm}: must be 1..{PWM_MAX}")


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
    pressurise_periods: int = 0,
    pressurise_half_s: float = 0.08,
    kind: str = "ident_balanced_square",
) -> Plan:
    """Hold start_mm for settle_s, a warm-up burst of ``warmup_periods`` periods and a hold (not
    recorded), then ``bursts`` times: ``periods_per_burst`` balanced square-wave periods (+amplitude for
    T_e, -amplitude for retract_ratio T_e, open loop), then hold start_mm for settle_s. Every burst, the
    warm-up's too, opens with the pressurising pulses (``pressurise_periods`` periods of two
    ``pressurise_half_s`` halves, :func:`pressurise_ticks`).

    The warm-up burst takes the first strokes after the board was prepared and leaves the rod where the hold
    brings it back to after a burst, so every recorded burst starts from the same rest. Burst i uses the
    half periods of seed ``seed + i`` (the warm-up ``seed - 1``), so every burst is a different
    excitation. The record window spans every burst and the holds between them; pulses and periods are
    both open-loop samples: the identification keeps the open-loop samples after each stretch's first
    :func:`pressurise_ticks`.
    """
    _check_burst_args(bursts, amplitude_pwm)
    settle = _ticks(settle_s, "settle_s")
    pulses = pressurise_ticks(pressurise_periods, pressurise_half_s)
    hold = {reg.POSITION_SETPOINT: start_mm, reg.MODE: int(Mode.POSITION)}
    steps: list[Step] = list(hold_position(0, start_mm))
    tick = settle
    record_start = settle
    for i in range(-1 if warmup_periods > 0 else 0, bursts):
        label = "warm-up" if i < 0 else f"burst {i + 1}"
        steps += _pressurise(tick, amplitude_pwm, pressurise_periods, pressurise_half_s, label)
        tick += pulses
        halves = balanced_half_periods(
            seed=seed + i,
            periods=warmup_periods if i < 0 else periods_per_burst,
            half_period_s=half_period_s,
            retract_ratio=retract_ratio,
        )
        for j, (n_ext, n_ret) in enumerate(halves):
            name = f"{label} period {j + 1}"
            steps.append(Write(tick, {PWM_OPEN_LOOP: amplitude_pwm, reg.MODE: int(Mode.OPEN_LOOP)}, name))
            steps.append(Write(tick + n_ext, {PWM_OPEN_LOOP: -amplitude_pwm}, name))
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
        pressurise_periods,
        pressurise_half_s,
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
    pressurise_periods: int = 0,
    pressurise_half_s: float = 0.08,
    kind: str = "ident_board_square",
) -> Plan:
    """Hold start_mm for settle_s, a warm-up burst of ``warmup_periods`` periods and a hold (not recorded),
    then ``bursts`` times: ``periods_per_burst`` periods of the board's square wave (excitation mode,
    +amplitude for T_e = SQUARE_HIGH_TICKS ticks, -amplitude for T_r = retract_ratio T_e, SQUARE_PERIOD =
    T_e + T_r), then hold start_mm for settle_s. Every burst, the warm-up's too, opens with the
    pressurising pulses (``pressurise_periods`` periods of two ``pressurise_half_s`` halves, host-written
    in open-loop mode, :func:`pressurise_ticks`); excitation mode is entered on the tick they end.

    The generator starts at phase 0 (high) on the tick excitation mode is entered and reads its registers
    there, so they are written with the MODE of each burst. (T_e, T_r) of the warm-up and of burst i are the
    first and the (i+1)-th of :func:`balanced_half_periods` with ``seed`` (one draw per burst, so the period
    varies from burst to burst). The warm-up burst leaves the rod where the hold brings it back to after a
    burst, so every recorded burst starts from the same rest. The record window spans every burst and the
    holds between them; the identification keeps the excitation-mode samples (the pulses, in open-loop
    mode, drop out).
    """
    _check_burst_args(bursts, amplitude_pwm)
    settle = _ticks(settle_s, "settle_s")
    pulses = pressurise_ticks(pressurise_periods, pressurise_half_s)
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
        steps += _pressurise(tick, amplitude_pwm, pressurise_periods, pressurise_half_s, label)
        tick += pulses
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
        pressurise_periods,
        pressurise_half_s,
    )
    record = Record(record_start, tick - settle - record_start)
    return Plan(kind, tuple(steps), record, MappingProxyType(params))


def pilot_square_plan(
    *,
    start_mm: float,
    amplitude_pwm: int,
    extend_s: float,
    retract_ratio: float,
    periods: int,
    settle_s: float,
    warmup_periods: int = 0,
    pressurise_periods: int = 0,
    pressurise_half_s: float = 0.08,
    on_board: bool = True,
    kind: str = "ident_pilot",
) -> Plan:
    """The pilot run: one burst of ``periods`` periods of the square wave (+amplitude for extend_s,
    -amplitude for retract_ratio x extend_s) with the bursts' warm-up burst and hold before it and their
    pressurising pulses, then hold start_mm for settle_s. On the board's generator
    (:func:`board_square_plan`, excitation mode) or, with ``on_board`` false, written by the host
    (:func:`balanced_square_plan`, open-loop mode): the same timing, the same start and the same pulses as
    the excitation it measures for."""
    if periods < 1:
        raise ValueError(f"periods = {periods}: the pilot needs at least one period")
    build = board_square_plan if on_board else balanced_square_plan
    return build(
        start_mm=start_mm,
        amplitude_pwm=amplitude_pwm,
        half_period_s=(extend_s, extend_s),
        retract_ratio=retract_ratio,
        periods_per_burst=periods,
        bursts=1,
        settle_s=settle_s,
        seed=1,  # one half period: any seed draws it (the host plan's warm-up takes seed - 1, >= 0)
        warmup_periods=warmup_periods,
        pressurise_periods=pressurise_periods,
        pressurise_half_s=pressurise_half_s,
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
    pressurise_periods: int,
    pressurise_half_s: float,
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
        "pressurise_periods": pressurise_periods,
        "pressurise_half_s": pressurise_half_s,
    }
