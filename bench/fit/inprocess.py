"""The bench's experiments run in process on the emulator's replay API (:mod:`emulator.replay`).

What a campaign does to a board over the link (docs/architecture.md), done to an
:class:`emulator.replay.Replay` directly, so that a plant can be evaluated thousands of times without a
process, a port or a store:

- :func:`run_plan`: the executor's sequence for one run (the fixture's RESET, the board idled, faults
  cleared, the run's registers written, then the plan's writes and fixture steps at their ticks) and its
  record window as the :class:`bench.report.runs.RunData` the report reads from a run database: the same
  samples (the wire's, converted by :func:`bench.records.sample_from_wire`), the same events;
- :func:`calibrate_valves`: ``pneumo-bench calibrate``'s procedure (the dead zones and the speed
  characteristic, :mod:`bench.workflows.calibration`) on an :class:`InProcessDrive`, which holds open-loop
  duties exactly as the workflow's drive does on a lockstep board (the device runs
  :data:`~bench.workflows.calibration.LOCKSTEP_CHUNK_TICKS` ticks per grant, so a phase ends at most that
  many ticks after its condition, as on the link).

This is the bench's one use of emulator code besides the launcher; it goes through the replay API only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.calibration.deadzone import DeadZone
from bench.calibration.geometry import StrokeGeometry, stroke_geometry
from bench.calibration.knee import DEFAULT_KNEE_COMMAND, knee_from_speed_curve
from bench.calibration.model import VelocityModel, eq6_model
from bench.calibration.result import DeadZones, ValveCalibration
from bench.calibration.speed import default_duties, speed_duties
from bench.experiments.plan import Fixture, Plan, Write
from bench.records import SAMPLE_FIELDS, TelemetrySample, sample_from_wire
from bench.report.runs import RunData, sample_arrays
from bench.workflows import calibration as cal
from emulator.replay import Replay, ReplayError
from protocol.constants import PWM_MAX, TICK_PERIOD_S, FaultBit, Mode

ALL_FAULTS = 0xFF
RUN_COMPLETED = "completed"
RUN_FAILED = "failed"
STREAM_NAMES = tuple(f.name for f in SAMPLE_FIELDS)


def prepare(replay: Replay, registers: Mapping[str, float]) -> None:
    """What the executor does before a plan (:func:`bench.experiments.executor.prepare_board`), after the
    fixture's RESET: idle, faults cleared, the run's registers written."""
    replay.reset()
    replay.write({"MODE": int(Mode.IDLE)})
    replay.write({"CLEAR_FAULTS": ALL_FAULTS})
    if registers:
        replay.write(registers)


def _apply_fixture(replay: Replay, step: Fixture) -> None:
    replay.fixture(payload_kg=step.payload_kg, clamped=step.clamped)


def run_plan(
    replay: Replay,
    plan: Plan,
    registers: Mapping[str, float],
    *,
    key: str = "",
    column: str = "experiment",
    experiment: str = "",
    variant: str = "",
    params: Mapping[str, Any] | None = None,
) -> RunData:
    """Run ``plan`` on ``replay`` from a reset board with ``registers`` (see the module doc); its record
    window as :class:`RunData` (status ``failed`` when the board refused a step: a latched fault)."""
    prepare(replay, registers)
    t0 = replay.tick
    start = t0 + plan.record.tick
    end = t0 + plan.record.end
    samples: list[TelemetrySample] = []
    events: list[dict[str, Any]] = []
    status, error = RUN_COMPLETED, ""
    groups = list(plan.groups())
    for rel, steps in [*groups, (plan.end_tick, ())]:
        target = t0 + rel
        if target > replay.tick:
            for tick, board_sample in replay.run(target - replay.tick):
                if start <= tick < end:
                    samples.append(sample_from_wire(board_sample, tick, 0))
        values: dict[str, float] = {}
        for step in steps:
            if isinstance(step, Fixture):
                _apply_fixture(replay, step)
            else:
                values.update(step.values)
        if values:
            try:
                replay.write(values)
            except ReplayError as exc:
                status, error = RUN_FAILED, str(exc)
                break
        for step in steps:
            event: dict[str, Any] = {
                "plan_tick": rel,
                "tick": target,
                "time_s": (target - start) * TICK_PERIOD_S,
                "label": step.label,
            }
            if isinstance(step, Write):
                event["write"] = dict(step.values)
            else:
                event["payload_kg"], event["clamped"] = step.payload_kg, step.clamped
            events.append(event)
    names = (key, column, experiment, variant)
    return _run_data(samples, start, events, registers, status, error, names, plan, params)


def _run_data(
    samples: Sequence[TelemetrySample],
    start: int,
    events: list[dict[str, Any]],
    registers: Mapping[str, float],
    status: str,
    error: str,
    names: tuple[str, str, str, str],
    plan: Plan,
    params: Mapping[str, Any] | None,
) -> RunData:
    key, column, experiment, variant = names
    columns = sample_arrays(samples, STREAM_NAMES, first=0)
    columns["time_s"] = (columns["tick"] - start) * TICK_PERIOD_S
    return RunData(
        key=key or experiment,
        column=column,
        experiment=experiment or plan.kind,
        kind=plan.kind,
        variant=variant,
        repeat=1,
        params=dict(params if params is not None else plan.params),
        status=status,
        db_path=Path(""),
        samples=columns,
        error=error,
        events=events,
        registers=dict(registers),
    )


def first_fault(run: RunData) -> str:
    """The faults the board latched during ``run``'s record window, by name ("" for none)."""
    faults = getattr(run, "faults", None)
    if faults is None or not faults.size:
        return ""
    bits = int(np.bitwise_or.reduce(faults))
    return ", ".join(f.name or "" for f in FaultBit if f & bits)


# --- the valve calibration --------------------------------------------------------------------------
class InProcessDrive:
    """:class:`bench.workflows.calibration.OpenLoopDrive` on a replay: the same :meth:`hold` (a command
    until a condition on the samples or a time limit, the faults and the guard checked on every sample,
    ``stop_at`` acting as an end stop), the device run ``LOCKSTEP_CHUNK_TICKS`` ticks at a time as the
    workflow grants them."""

    def __init__(self, replay: Replay, geometry: StrokeGeometry, chunk_ticks: int = cal.LOCKSTEP_CHUNK_TICKS):
        self.replay = replay
        self.geometry = geometry
        self.tick_s = TICK_PERIOD_S
        self.chunk_ticks = chunk_ticks
        self.first_tick: int | None = None
        self._pending: list[TelemetrySample] = []
        self._seen = -1
        self.position_mm: float = math.nan
        self.travel_mm: tuple[float, float] = (math.inf, -math.inf)

    async def command(self, duty_pwm: int | None) -> int:
        """Write the open-loop duty (None: idle); the tick from which it applies."""
        if duty_pwm is None:
            self.replay.write({"MODE": int(Mode.IDLE)})
        else:
            self.replay.write({"PWM_OPEN_LOOP": int(duty_pwm), "MODE": int(Mode.OPEN_LOOP)})
        return self.replay.tick

    def _sample(self) -> TelemetrySample:
        if not self._pending:
            self._pending = [sample_from_wire(s, t, 0) for t, s in self.replay.run(self.chunk_ticks)]
        sample = self._pending.pop(0)
        self._seen = max(self._seen, sample.tick)
        return sample

    async def hold(
        self,
        duty_pwm: int | None,
        *,
        max_s: float,
        until: cal.Condition | None = None,
        stop_at: float | None = None,
        what: str = "",
    ) -> cal.Segment:
        """As :meth:`bench.workflows.calibration.OpenLoopDrive.hold`."""
        sign = 0 if not duty_pwm else (1 if duty_pwm > 0 else -1)

        def wanted() -> int | None:
            if stop_at is not None and sign and sign * (self.position_mm - stop_at) < 0.0:
                return sign * PWM_MAX
            return duty_pwm

        applied = wanted()
        written = await self.command(applied)
        if self.first_tick is None:
            self.first_tick = written
        last = written + max(1, round(max_s / self.tick_s))
        samples: list[TelemetrySample] = []
        ended = "timeout"
        while True:
            sample = self._sample()
            if sample.tick < written:
                continue
            samples.append(sample)
            self.position_mm = sample.position_mm
            low, high = self.travel_mm
            self.travel_mm = (min(low, sample.position_mm), max(high, sample.position_mm))
            if sample.faults & cal.BLOCKING_FAULTS:
                raise cal.CalibrationError(
                    f"the board latched faults 0x{sample.faults & cal.BLOCKING_FAULTS:02X} at "
                    f"{sample.position_mm:.2f} mm ({what or 'calibration'}, duty {applied})"
                )
            if applied and self.geometry.beyond_guard(sample.position_mm, applied):
                await self.command(None)
                raise cal.CalibrationError(
                    f"stopped {what or 'the calibration'}: duty {applied} drove the rod to "
                    f"{sample.position_mm:.2f} mm, near the soft limits"
                )
            if until is not None and until(samples):
                ended = "until"
                break
            if sample.tick >= last:
                break
            if (now := wanted()) != applied:
                applied = now
                await self.command(applied)
        tick = np.fromiter((s.tick for s in samples), dtype=np.int64, count=len(samples))
        pwm = np.fromiter((s.pwm for s in samples), dtype=np.int64, count=len(samples))
        x = np.fromiter((s.position_mm for s in samples), dtype=np.float64, count=len(samples))
        f = np.fromiter((s.force_n for s in samples), dtype=np.float64, count=len(samples))
        return cal.Segment(duty_pwm, tick, x, f, pwm, ended, self.tick_s)

    async def read_position(self) -> float:
        if not math.isfinite(self.position_mm):
            self.position_mm = self.replay.read("POSITION") * 0.01
        return self.position_mm

    @property
    def device_s(self) -> float:
        return 0.0 if self.first_tick is None else max(0, self._seen + 1 - self.first_tick) * self.tick_s


async def calibrate_valves(
    replay: Replay,
    *,
    model: VelocityModel | None = None,
    knee_command_pwm: int = DEFAULT_KNEE_COMMAND,
) -> ValveCalibration:
    """``pneumo-bench calibrate`` on a reset replay (the workflow's own procedures on an
    :class:`InProcessDrive`); the board ends idle, its registers as they were."""
    velocity = model or eq6_model()
    replay.reset()
    soft_min = replay.read("SOFT_MIN") * 0.01
    soft_max = replay.read("SOFT_MAX") * 0.01
    geometry = stroke_geometry(soft_min, soft_max)
    drive: Any = InProcessDrive(replay, geometry)
    try:
        extend: DeadZone = await cal.measure_deadzone(drive, 1)
        retract = await cal.measure_deadzone(drive, -1, opens_at=extend.first_open_pwm)
        zones = DeadZones(extend, retract)
        measured, skipped = speed_duties(zones.used_pwm, default_duties(zones.used_pwm))
        moving = min(PWM_MAX, max(extend.first_open_pwm, retract.first_open_pwm) + cal.MOVE_MARGIN_PWM)
        curve = await cal.measure_speed_curve(drive, measured, skipped, moving_pwm=moving)
    finally:
        await drive.command(None)
    points = curve.measured()
    if not points:
        raise cal.CalibrationError("no speed stroke crossed the measuring window in both directions")
    knee = knee_from_speed_curve(
        points,
        deadzone_pwm=zones.used_pwm,
        speed_gain_mm_s_per_pwm=velocity.speed_gain_mm_s_per_pwm,
        knee_command_pwm=knee_command_pwm,
    )
    return ValveCalibration(
        board=replay.board.address,
        deadzone=zones,
        speed=curve,
        knee=knee,
        model=velocity,
        soft_limits_mm=geometry.soft_limits_mm,
        windows_mm=(geometry.extend_window_mm, geometry.retract_window_mm),
        device_s=drive.device_s,
        travel_mm=drive.travel_mm,
        registers_before={},
    )
