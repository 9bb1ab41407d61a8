"""The emulated board as a commissioned board comes up: what a calibration would have saved for its plant.

A real board leaves commissioning with its valves calibrated and its configuration in non-volatile memory
(docs/calibration.md). The emulator's boards come up the same way: at start, before the first tick, a
quick in-process calibration on a twin of each board's plant (the plant alone, stepped directly: no
firmware, no link) measures what ``pneumo-bench calibrate`` measures over the wire, by the same rules, and
the board's store is initialised with it (:func:`commissioned_registers`). The plant's parameters decide
the result, so it follows the plant when the plant changes; nothing here holds a number of today's plant.

- ``PWM_DEADZONE``: the valves' opening threshold, the smallest duty that opens either valve from rest
  (probe: 0.5 s of the duty held on a free rod at mid-stroke with vented chambers; opened when the force
  reading moves by more than one ADC count or the rod by 0.1 mm in the duty's direction, the rules of
  ``bench/calibration/deadzone.py``), the larger of the two directions, found by bisection;
- ``POSITION_KNEE_COMMAND`` 180 and ``POSITION_KNEE_PWM``: the knee rule of docs/calibration.md, the duty
  at which the mean of the extending and the retracting steady speed (a stroke from a full-PWM run-up into
  a turn point 25 mm inside the soft limit, measured over the 30 mm window 45 mm before the far turn point,
  as ``calibrate`` strokes) equals the position model's speed for the command 180 (eq 6, the board's
  POSITION bank), interpolated between the two measured duties that bracket it;
- the design choices of the working configuration (bench/campaigns/paper.toml's experiment column):
  ``POSITION_DEADBAND`` 0.05 mm, ``FORCE_PWM_DITHER`` on, ``CONTROL_LAW`` offset-free.

The linear plant (eq 6 and 7) has no valves to calibrate: its board comes up with the table's defaults.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import lru_cache
from typing import Any, Final

from emulator.plant import make_plant
from emulator.plant.base import Plant
from protocol.constants import (
    FORCE_ADC_SLOPE_N,
    POSITION_COUNT_MM,
    PWM_MAX,
    TICK_PERIOD_S,
    ControlLaw,
)
from protocol.registers import by_name
from protocol.values import force_count_to_n, to_engineering

KNEE_COMMAND_PWM: Final = 180
"""u_k, the command at the knee (as ``pneumo-bench calibrate`` and bench/campaigns/paper.toml)."""
DESIGN_REGISTERS: Final[dict[str, int]] = {
    "POSITION_DEADBAND": 5,  # 0.05 mm: the valves rest instead of hunting around the setpoint
    "FORCE_PWM_DITHER": 1,  # the force loop's rounding residual carried to the next tick
    "CONTROL_LAW": int(ControlLaw.OFFSET_FREE),  # no steady-state error on a plant unlike its model
}
"""The commissioned design choices (raw), beside what is measured (module doc, docs/calibration.md)."""

PROBE_TICKS: Final = 50
"""A dead-zone probe holds its duty this long (0.5 s)."""
OPENING_FORCE_N: Final = 1.5 * FORCE_ADC_SLOPE_N
OPENING_MOTION_MM: Final = 0.1
SUSTAINED_FORCE_N: Final = 0.6 * FORCE_ADC_SLOPE_N
SMOOTHING: Final = 5
SUSTAINED: Final = 20
TURN_MARGIN_MM: Final = 25.0
WINDOW_MM: Final = 30.0
RUNOUT_MM: Final = 45.0
SPEED_DUTY_STEPS: Final = (3, 6, 10, 15, 20, 30, 40, 60, 80, 100, 130, 160)
"""Duties of the speed characteristic above the largest closed duty (and 255), as ``calibrate``'s."""
STROKE_TICKS: Final = 1_000
"""Longest a run-up or a stroke may take before it counts as missed (10 s)."""
HOST_LATENCY_TICKS: Final = 1
"""A host reacting to telemetry commands the tick after the sample it saw (as ``calibrate`` in lockstep)."""
GENTLE_MARGIN_PWM: Final = 11
"""The gentle duty that first moves the rod towards the strokes: the largest closed duty + 11."""

NewPlant = Callable[[], Plant]


def _moving_mean(values: list[float], n: int) -> list[float]:
    if len(values) < n:
        return [sum(values) / len(values)] if values else []
    return [sum(values[i : i + n]) / n for i in range(len(values) - n + 1)]


def opens(new_plant: NewPlant, direction: int, duty: int) -> bool:
    """Whether ``duty`` held from rest opens the valve of ``direction`` (+1 extends, -1 retracts)."""
    plant = new_plant()
    rest_f = force_count_to_n(plant.force_count)
    rest_x = plant.position_counts * POSITION_COUNT_MM
    forces, positions = [], []
    for _ in range(PROBE_TICKS):
        plant.step(direction * duty)
        forces.append(force_count_to_n(plant.force_count))
        positions.append(plant.position_counts * POSITION_COUNT_MM)
    force_change = max(direction * (f - rest_f) for f in _moving_mean(forces, SMOOTHING))
    motion = max(direction * (x - rest_x) for x in _moving_mean(positions, SMOOTHING))
    sustained = direction * (sum(forces[-SUSTAINED:]) / SUSTAINED - rest_f)
    return force_change >= OPENING_FORCE_N or sustained >= SUSTAINED_FORCE_N or motion >= OPENING_MOTION_MM


def opening_threshold(new_plant: NewPlant, direction: int) -> int | None:
    """The smallest duty that opens the valve of ``direction`` (None: not even 255)."""
    if not opens(new_plant, direction, PWM_MAX):
        return None
    closed, opened = 0, PWM_MAX
    while opened - closed > 1:
        middle = (closed + opened) // 2
        if opens(new_plant, direction, middle):
            opened = middle
        else:
            closed = middle
    return opened


class _Rod:
    """One plant driven as ``calibrate`` drives it over the link: each command lands one tick after the
    sample that prompted it (:data:`HOST_LATENCY_TICKS`)."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self._pending = [0] * HOST_LATENCY_TICKS

    @property
    def position_mm(self) -> float:
        return self.plant.position_counts * POSITION_COUNT_MM

    def hold(self, duty: Callable[[float], int], until: Callable[[float], bool]) -> list[float] | None:
        """Positions sampled while ``duty(position)`` is commanded, up to the first where ``until`` holds
        (None: not within STROKE_TICKS)."""
        positions = []
        for _ in range(STROKE_TICKS):
            x = self.position_mm
            positions.append(x)
            if until(x):
                return positions
            self._pending.append(duty(x))
            self.plant.step(self._pending.pop(0))
        return None


def _slope_mm_s(positions: list[float]) -> float:
    t = [i * TICK_PERIOD_S for i in range(len(positions))]
    mean_t, mean_x = sum(t) / len(t), sum(positions) / len(positions)
    num = sum((a - mean_t) * (b - mean_x) for a, b in zip(t, positions, strict=True))
    return num / sum((a - mean_t) ** 2 for a in t)


def stroke_speed(rod: _Rod, direction: int, duty: int, soft_limits_mm: tuple[float, float]) -> float | None:
    """The steady speed (mm/s) of one stroke at ``duty`` in ``direction``, as ``calibrate`` strokes
    (docs/calibration.md): the rod taken past the window if it is nearer its start side, a full-PWM run-up
    the other way into the turn point, which then holds it like an end stop while the duty is applied, and
    the least-squares slope over the crossing of the measuring window. None when the stroke misses."""
    low_turn, high_turn = soft_limits_mm[0] + TURN_MARGIN_MM, soft_limits_mm[1] - TURN_MARGIN_MM
    if direction > 0:
        turn, entry, exit_ = low_turn, high_turn - RUNOUT_MM - WINDOW_MM, high_turn - RUNOUT_MM
    else:
        turn, entry, exit_ = high_turn, low_turn + RUNOUT_MM + WINDOW_MM, low_turn + RUNOUT_MM
    if direction * (rod.position_mm - entry) < 0.0:
        rod.hold(lambda x: direction * PWM_MAX, lambda x: direction * (x - entry) >= 0.0)
    if rod.hold(lambda x: -direction * PWM_MAX, lambda x: direction * (x - turn) <= 0.0) is None:
        return None
    positions = rod.hold(
        lambda x: direction * (PWM_MAX if direction * (x - turn) < 0.0 else duty),
        lambda x: direction * (x - exit_) >= 0.0,
    )
    if positions is None:
        return None
    inside = [i for i, x in enumerate(positions) if direction * (x - entry) >= 0.0]
    crossing = positions[max(inside[0] - 1, 0) :] if inside else []
    return direction * _slope_mm_s(crossing) if len(crossing) >= 5 else None


def position_speed_gain_mm_s() -> float:
    """The position model's steady speed per PWM count, B(1) / A'(1) / Ts with A' = A with its pole nearest
    z = 1 divided out (docs/calibration.md, the knee rule; bench/calibration/model.py), of the board's
    POSITION bank defaults (eq 6)."""
    a = [to_engineering(by_name(f"POSITION_A{i}"), by_name(f"POSITION_A{i}").default) for i in (1, 2, 3)]
    b = [to_engineering(by_name(f"POSITION_C{i}"), by_name(f"POSITION_C{i}").default) for i in (1, 2, 3)]
    # the real root of z^3 + a1 z^2 + a2 z + a3 nearest 1 (Newton from 1), then A = (1 - p z^-1) A'
    p = 1.0
    for _ in range(50):
        value = ((p + a[0]) * p + a[1]) * p + a[2]
        slope = (3 * p + 2 * a[0]) * p + a[1]
        p -= value / slope
    c1 = a[0] + p
    c2 = -a[2] / p
    return sum(b) / (1.0 + c1 + c2) / TICK_PERIOD_S


def knee_pwm(
    new_plant: NewPlant, closed_pwm: int, threshold_pwm: int, soft_limits_mm: tuple[float, float]
) -> int:
    """p_k by the knee rule (module doc): the strokes of ``calibrate``'s speed characteristic on one rod
    (a gentle warm-up, then at each duty upwards an extending and a retracting stroke) until the mean speed
    reaches the model's speed at u_k, interpolated between the bracketing two duties (the largest closed
    duty counts as zero speed); 254 when even 255 is slower."""
    target = position_speed_gain_mm_s() * KNEE_COMMAND_PWM
    rod = _Rod(new_plant())
    high_turn = soft_limits_mm[1] - TURN_MARGIN_MM
    gentle = min(closed_pwm + GENTLE_MARGIN_PWM, PWM_MAX)
    rod.hold(lambda x: gentle, lambda x: x >= high_turn - RUNOUT_MM)
    rod.hold(lambda x: PWM_MAX, lambda x: x >= high_turn)
    duties = sorted({min(closed_pwm + step, PWM_MAX) for step in SPEED_DUTY_STEPS} | {PWM_MAX})
    previous = (float(closed_pwm), 0.0)
    for duty in duties:
        extending = stroke_speed(rod, 1, duty, soft_limits_mm)
        retracting = stroke_speed(rod, -1, duty, soft_limits_mm)
        if extending is None or retracting is None:
            continue
        speed = (extending + retracting) / 2.0
        if speed >= target:
            d0, s0 = previous
            exact = d0 + (target - s0) * (duty - d0) / (speed - s0) if speed > s0 else float(duty)
            return int(min(PWM_MAX - 1, max(threshold_pwm + 1, round(exact))))
        previous = (float(duty), speed)
    return PWM_MAX - 1


def commissioned_registers(
    plant_kind: str, plant_params: Any, build_defaults: Mapping[str, int]
) -> dict[str, int]:
    """The raw register values a commissioned board of this plant holds in its store beyond
    ``build_defaults`` (the table's defaults with the plant's limits): module doc."""
    if plant_kind != "nonlinear":
        return {}
    return dict(_measure(plant_params, _soft_limits(build_defaults)))


def _soft_limits(build_defaults: Mapping[str, int]) -> tuple[float, float]:
    low, high = by_name("SOFT_MIN"), by_name("SOFT_MAX")
    return (
        build_defaults.get(low.name, low.default) * low.scale,
        build_defaults.get(high.name, high.default) * high.scale,
    )


@lru_cache(maxsize=16)
def _measure(plant_params: Any, soft_limits_mm: tuple[float, float]) -> tuple[tuple[str, int], ...]:
    """The measurement for one plant (cached per process: boards on the same plant share it)."""

    def new_plant() -> Plant:
        return make_plant("nonlinear", plant_params, seed=0)

    thresholds = [opening_threshold(new_plant, d) for d in (1, -1)]
    if None in thresholds:  # a valve that never opens: nothing to compensate with
        return tuple(DESIGN_REGISTERS.items())
    threshold = max(thresholds)  # type: ignore[type-var]
    registers = {"PWM_DEADZONE": threshold, **DESIGN_REGISTERS}
    knee = knee_pwm(new_plant, threshold - 1, threshold, soft_limits_mm)
    if threshold < knee < PWM_MAX:
        registers.update(POSITION_KNEE_COMMAND=KNEE_COMMAND_PWM, POSITION_KNEE_PWM=knee)
    return tuple(registers.items())
