"""``pneumo-bench calibrate`` as a library call: measure the valves of a connected board, derive and write
the compensation registers, save the record.

Only what a real board offers is used: open-loop PWM (PWM_OPEN_LOOP, MODE), the encoder and the force ADC
in telemetry, the soft limits and the latched faults. Between probes the board is brought to a known state
as an operator would (:mod:`bench.calibration.rest`, :mod:`bench.calibration.geometry`):

1. **Dead zone**, each direction (:mod:`bench.calibration.deadzone`): from the centre of the soft limits,
   chambers vented (idle until force and position are at rest), hold a duty for at most 0.5 s and see
   whether the force reading or the encoder moves; duties chosen by doubling, then bisection.
2. **Speed characteristic** (:mod:`bench.calibration.speed`): at each duty, an extending and a retracting
   stroke through a measuring window, each started from a full-PWM run the other way into a turn point
   inside the soft limits, which then holds the rod as an end stop would until the duty moves it (the
   prototype pressed into the real end stops, which lie beyond the soft limits; docs/calibration.md says
   why the turn point must hold the rod: the stroke's exhausting chamber is at supply pressure and would
   push it back).
3. **Knee** (:mod:`bench.calibration.knee`): the duty at which the measured speed is the position model's
   (eq 6 by default, :mod:`bench.calibration.model`) for the knee command.

The procedure steers by telemetry (every tick): each phase ends on what the samples show (the rod past a
position, the force back at rest, the valve seen open) or at its time limit, and any duty that drives the
rod near a soft limit is stopped at once. In lockstep the device runs a couple of ticks per grant, so a
phase ends within two ticks of its condition; in real time the host's reaction is the link's latency.
Whatever ends the procedure (an error, Ctrl-C) leaves the board idle.

:func:`calibrate_valves` measures on an open client (the campaign's entry point), :func:`apply_calibration`
writes and reads back the registers, :func:`run_calibration` does the whole command from
:class:`CalibrateOptions` (session, measurement, write, file).
"""

from __future__ import annotations

import contextlib
import json
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from bench.calibration.deadzone import (
    DIRECTION_NAMES,
    PROBE_HOLD_S,
    DeadZone,
    DeadZoneSearch,
    ProbeResult,
    deadzone_from_probes,
    probe_result,
)
from bench.calibration.document import calibration_document, json_text, registers_from_document, toml_text
from bench.calibration.errors import CalibrationError, CalibrationFileError, ModelError
from bench.calibration.geometry import RUNOUT_MM, StrokeGeometry, stroke_geometry
from bench.calibration.knee import DEFAULT_KNEE_COMMAND, knee_from_speed_curve
from bench.calibration.model import VelocityModel, eq6_model, velocity_model
from bench.calibration.rest import RestState, rest_state
from bench.calibration.result import DESIGN_REGISTERS, MEASURED_REGISTERS, DeadZones, ValveCalibration
from bench.calibration.speed import (
    SpeedCurve,
    SpeedPoint,
    Stroke,
    StrokeMissed,
    StrokeSpeed,
    default_duties,
    speed_duties,
    steady_speed,
)
from bench.client import BoardClient, TelemetryStream, convert
from bench.errors import BenchError, BoardNotIdle, LinkError, UsageError, VerifyFailed
from bench.identify.errors import DataError
from bench.records import TelemetrySample
from bench.workflows.model_files import load_model
from bench.workflows.nvstore import SaveResult, save_configuration
from bench.workflows.session import SessionOptions, open_session
from protocol.constants import (
    BRIDGE_ADDRESS,
    DEFAULT_ACTUATOR_ADDRESS,
    PWM_MAX,
    TICK_PERIOD_S,
    DeviceKind,
    FaultBit,
    Mode,
    TimeMode,
)
from protocol.meta import package_version

LOCKSTEP_CHUNK_TICKS: int = 2
"""Lockstep: ticks granted at a time; a phase ends at most this many ticks after its condition is seen."""

TELEMETRY_TIMEOUT_S: float = 2.0
"""Wall time without a sample after which the device is asked for its tick (lockstep) or the link is given
up (real time: the board streams every tick, 2 s of silence is a dead link)."""

VENT_MAX_S: float = 10.0
"""Longest wait for the force reading and the rod to come to rest after the valves close."""

MOVE_MARGIN_PWM: int = 10
"""The rod is moved between phases at this many counts above the smallest duty known to open the valves:
from vented chambers a duty well above the dead zone makes the rod lunge (docs/plant.md)."""

MOVE_LADDER_PWM: tuple[int, ...] = (64, 128, 255)
"""Duties tried in turn to move the rod before any is known to open the valves (a rod that starts at rest
outside the probe region)."""

RECENTRE_MAX_S: float = 5.0
RUNUP_PWM: int = PWM_MAX
"""A speed stroke's run-up: full PWM the other way (the exhausting chamber of the stroke fills to supply)."""
RUNUP_MAX_S: float = 4.0
STROKE_MAX_S: float = 8.0
"""Longest a speed stroke may take to cross the window (a stroke that does not is missed, not an error)."""
STALL_S: float = 1.5
STALL_MM: float = 0.5
"""A stroke that has not moved STALL_MM in its direction over the last STALL_S has stalled."""

BLOCKING_FAULTS: int = int(FaultBit.WATCHDOG | FaultBit.SOFT_LIMIT | FaultBit.FORCE_LIMIT | FaultBit.SENSOR)
"""Latched faults that idle the board (docs/protocol.md); OVERRUN is only a warning."""

CALIBRATION_SUFFIXES: tuple[str, ...] = (".toml", ".json")

BOARD_READS: tuple[str, ...] = (
    "MODE",
    "FAULTS",
    "SOFT_MIN",
    "SOFT_MAX",
    *MEASURED_REGISTERS,
    *DESIGN_REGISTERS,
)


@dataclass(frozen=True)
class CalibrationProgress:
    """A step of the procedure done: the phase (``deadzone``, ``speed``), the direction (+1, -1; 0 for
    neither), the step's number in its phase and how many there are (None when the search decides), and a
    line saying what was measured."""

    phase: str
    direction: int
    step: int
    total: int | None
    detail: str


Progress = Callable[[CalibrationProgress], None]


# --- the record of one phase --------------------------------------------------------------------------
@dataclass(frozen=True)
class Segment:
    """The samples of one phase (a held duty, or None for idle) from the tick it took effect, the duty each
    sample was taken under, and why it ended: ``until`` (its condition), ``timeout``."""

    duty_pwm: int | None
    tick: npt.NDArray[np.int64]
    position_mm: npt.NDArray[np.float64]
    force_n: npt.NDArray[np.float64]
    pwm: npt.NDArray[np.int64]
    ended: str
    tick_s: float = TICK_PERIOD_S

    @property
    def t_s(self) -> npt.NDArray[np.float64]:
        return np.asarray(self.tick, dtype=float) * self.tick_s

    @property
    def last_position_mm(self) -> float:
        return float(self.position_mm[-1]) if self.position_mm.size else math.nan


def _arrays(samples: Sequence[TelemetrySample], tick_s: float) -> tuple[npt.NDArray[np.float64], ...]:
    t = np.fromiter((s.tick for s in samples), dtype=np.float64, count=len(samples)) * tick_s
    x = np.fromiter((s.position_mm for s in samples), dtype=np.float64, count=len(samples))
    f = np.fromiter((s.force_n for s in samples), dtype=np.float64, count=len(samples))
    return t, x, f


def _fault_names(bits: int) -> str:
    return ", ".join(f.name or "" for f in FaultBit if f & bits) or "none"


Condition = Callable[[Sequence[TelemetrySample]], bool]


class OpenLoopDrive:
    """Holds open-loop duties on one board and follows its telemetry sample by sample (module doc).

    :meth:`hold` writes a command and returns the samples under it once a condition on them holds or a time
    limit is reached. Every sample is checked for latched faults, and a duty that drives the rod past the
    geometry's guard is stopped at once (CalibrationError). With ``stop_at`` the position acts as an end
    stop: while the rod is beyond it (on the side the duty drives away from), full PWM in the duty's
    direction is applied instead, as an end stop would push back, and the duty again once the rod is back.
    """

    def __init__(
        self,
        client: BoardClient,
        board: int,
        telemetry: TelemetryStream,
        geometry: StrokeGeometry,
        *,
        chunk_ticks: int = LOCKSTEP_CHUNK_TICKS,
    ) -> None:
        self.client = client
        self.board = board
        self.telemetry = telemetry
        self.geometry = geometry
        self.tick_s = client.tick_s
        self.lockstep = client.time_mode is TimeMode.LOCKSTEP
        self.chunk_ticks = chunk_ticks
        self._granted: int | None = None
        self._seen = -1
        self.first_tick: int | None = None
        self.position_mm: float = math.nan
        self.travel_mm: tuple[float, float] = (math.inf, -math.inf)
        """The lowest and the highest position seen during the procedure."""

    async def command(self, duty_pwm: int | None) -> int:
        """Write the open-loop duty (None: idle, valves closed); return the device tick of the write (TICK,
        the ticks run so far: the command applies from the tick of that index on)."""
        if duty_pwm is None:
            values: dict[str, float] = {"MODE": int(Mode.IDLE)}
        else:
            values = {"PWM_OPEN_LOOP": int(duty_pwm), "MODE": int(Mode.OPEN_LOOP)}
        return await self.client.write(self.board, values)

    async def _sample(self) -> TelemetrySample:
        """The next sample; in lockstep, credit is granted a chunk at a time once the device has used it."""
        while True:
            if self.lockstep and self.telemetry.queued == 0:
                if self._granted is None:
                    state = await self.client.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
                    self._granted = state["TICK"] + state["CREDIT_REMAINING"]
                if self._granted <= self._seen + 1:  # the sample of tick k is taken as TICK goes to k + 1
                    await self.client.grant_ticks(self.chunk_ticks)
                    self._granted += self.chunk_ticks
            try:
                sample = await self.telemetry.get(TELEMETRY_TIMEOUT_S)
            except TimeoutError:
                if not self.lockstep:
                    raise LinkError(
                        f"no telemetry from board 0x{self.board:02X} for {TELEMETRY_TIMEOUT_S:g} s"
                    ) from None
                tick = await self.client.device_tick()
                if self._granted is not None and tick >= self._granted:
                    self._seen = max(self._seen, tick - 1)  # the samples were lost: go on granting
                continue
            self._seen = max(self._seen, sample.tick)
            return sample

    async def hold(
        self,
        duty_pwm: int | None,
        *,
        max_s: float,
        until: Condition | None = None,
        stop_at: float | None = None,
        what: str = "",
    ) -> Segment:
        """Hold a command until ``until(samples so far)`` is true or ``max_s`` of device time has passed
        (``stop_at``: an end stop there, see the class doc)."""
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
            sample = await self._sample()
            if sample.tick < written:
                continue  # taken under the previous command (a write applies from tick ``written`` on)
            samples.append(sample)
            self.position_mm = sample.position_mm
            low, high = self.travel_mm
            self.travel_mm = (min(low, sample.position_mm), max(high, sample.position_mm))
            if sample.faults & BLOCKING_FAULTS:
                raise CalibrationError(
                    f"the board latched {_fault_names(sample.faults & BLOCKING_FAULTS)} at "
                    f"{sample.position_mm:.2f} mm ({what or 'calibration'}, duty {applied}); it is idle now"
                )
            if applied and self.geometry.beyond_guard(sample.position_mm, applied):
                await self.command(None)
                low, high = self.geometry.soft_limits_mm
                raise CalibrationError(
                    f"stopped {what or 'the calibration'}: duty {applied} drove the rod to "
                    f"{sample.position_mm:.2f} mm, near the soft limits {low:g} .. {high:g} mm"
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
        _, x, f = _arrays(samples, self.tick_s)
        return Segment(duty_pwm, tick, x, f, pwm, ended, self.tick_s)

    async def read_position(self) -> float:
        """The encoder position from the POSITION register (before any sample has been seen)."""
        if not math.isfinite(self.position_mm):
            self.position_mm = float((await self.client.read(self.board, ["POSITION"]))["POSITION"])
        return self.position_mm

    @property
    def device_s(self) -> float:
        """Device time since the first command."""
        return 0.0 if self.first_tick is None else max(0, self._seen + 1 - self.first_tick) * self.tick_s


# --- the procedure ------------------------------------------------------------------------------------
def _rested(tick_s: float) -> Condition:
    def check(samples: Sequence[TelemetrySample]) -> bool:
        return len(samples) % 5 == 0 and rest_state(*_arrays(samples, tick_s)).settled

    return check


def _past(position_mm: float, direction: int) -> Condition:
    """Condition: the rod is at or beyond ``position_mm`` in ``direction``."""

    def check(samples: Sequence[TelemetrySample]) -> bool:
        return direction * (samples[-1].position_mm - position_mm) >= 0.0

    return check


def _stalled(direction: int, duty: int, tick_s: float) -> Condition:
    """Condition: over the last STALL_S the rod has moved less than STALL_MM in ``direction`` under the
    duty itself (while a turn point holds the rod with full PWM it is not stalled, it is held)."""
    window = max(2, round(STALL_S / tick_s))

    def check(samples: Sequence[TelemetrySample]) -> bool:
        if len(samples) <= window:
            return False
        recent = samples[-1 - window :]
        if duty != PWM_MAX and any(abs(s.pwm) == PWM_MAX for s in recent):
            return False
        return direction * (recent[-1].position_mm - recent[0].position_mm) < STALL_MM

    return check


async def vent(drive: OpenLoopDrive) -> RestState:
    """Idle the board (both 3/2 valves exhaust) until force and position are at rest (module doc)."""
    seg = await drive.hold(None, max_s=VENT_MAX_S, until=_rested(drive.tick_s), what="venting")
    state = rest_state(seg.t_s, seg.position_mm, seg.force_n)
    if not state.settled:
        raise CalibrationError(
            f"the force reading and the rod did not come to rest within {VENT_MAX_S:g} s of closing the "
            f"valves (force drifting {state.force_drift_n:.2f} N, position {state.position_drift_mm:.3f} mm "
            "per 0.3 s): is the rod free, is a chamber leaking in?"
        )
    return state


async def move_towards(drive: OpenLoopDrive, target_mm: float, duties: Sequence[int], what: str) -> None:
    """Drive the rod past ``target_mm``, trying each duty in turn for RECENTRE_MAX_S (the first that moves
    it there wins; weaker ones first, so that a rod at rest does not lunge)."""
    here = await drive.read_position()
    sign = 1 if target_mm > here else -1
    for duty in duties:
        seg = await drive.hold(sign * duty, max_s=RECENTRE_MAX_S, until=_past(target_mm, sign), what=what)
        if seg.ended == "until":
            return
    raise CalibrationError(
        f"{what}: the rod did not get to {target_mm:g} mm at duties up to {sign * duties[-1]} within "
        f"{RECENTRE_MAX_S:g} s each (it is at {drive.position_mm:.2f} mm): is it free, is the supply on?"
    )


async def rest_in_probe_region(drive: OpenLoopDrive, duties: Sequence[int]) -> RestState:
    """Vent, and when the rod rests outside the probe region (between the turn points), move it to the
    centre and vent again (an idle rod drifts while its chambers exhaust, so up to three tries)."""
    low, high = drive.geometry.probe_region_mm
    state = await vent(drive)
    for _ in range(3):
        if low <= state.position_mm <= high:
            return state
        await move_towards(drive, drive.geometry.centre_mm, duties, "moving the rod to the centre")
        state = await vent(drive)
    raise CalibrationError(
        f"the rod does not come to rest between {low:g} and {high:g} mm (it rests at {state.position_mm:.2f}"
        " mm after being moved to the centre three times): is it free, level, unloaded?"
    )


def _opened(direction: int, duty: int, rest: RestState, tick_s: float) -> Condition:
    def check(samples: Sequence[TelemetrySample]) -> bool:
        result = probe_result(
            direction,
            duty,
            *_arrays(samples, tick_s),
            rest_force_n=rest.force_n,
            rest_position_mm=rest.position_mm,
        )
        return result.opened

    return check


def _moving_duties(opens_at: int | None) -> tuple[int, ...]:
    """Duties to move the rod with: a little above a duty known to open the valves, then the ladder's
    stronger duties (a valve whose armature opens slowly barely lifts just above its threshold), or the
    ladder up from a quarter of full PWM before one is known."""
    if opens_at is not None:
        gentle = min(PWM_MAX, opens_at + MOVE_MARGIN_PWM)
        return (gentle, *(d for d in MOVE_LADDER_PWM if d > gentle))
    return MOVE_LADDER_PWM


async def measure_deadzone(
    drive: OpenLoopDrive, direction: int, *, opens_at: int | None = None, progress: Progress | None = None
) -> DeadZone:
    """One direction's dead zone (:mod:`bench.calibration.deadzone`), the board left idle and at rest.
    ``opens_at``: a duty known to open the valves (moving the rod back to the centre uses it)."""
    search = DeadZoneSearch()
    probes: list[ProbeResult] = []
    name = DIRECTION_NAMES[direction]
    while (duty := search.next_duty()) is not None:
        known = [d for d in (search.open_min, opens_at) if d is not None]
        rest = await rest_in_probe_region(drive, _moving_duties(min(known) if known else None))
        seg = await drive.hold(
            direction * duty,
            max_s=PROBE_HOLD_S,
            until=_opened(direction, duty, rest, drive.tick_s),
            what=f"dead-zone probe {name}",
        )
        result = probe_result(
            direction,
            duty,
            seg.t_s,
            seg.position_mm,
            seg.force_n,
            rest_force_n=rest.force_n,
            rest_position_mm=rest.position_mm,
        )
        probes.append(result)
        search.record(duty, result.opened)
        if progress is not None:
            verdict = "opened" if result.opened else "closed"
            detail = (
                f"dead zone {name}: duty {direction * duty} {verdict} (force {result.force_change_n:+.2f} N, "
                f"rod {result.motion_mm:+.2f} mm in {result.held_s:.2f} s)"
            )
            progress(CalibrationProgress("deadzone", direction, len(probes), None, detail))
    await vent(drive)
    return deadzone_from_probes(direction, probes)


async def stroke(drive: OpenLoopDrive, direction: int, duty: int) -> Stroke:
    """One speed stroke (:mod:`bench.calibration.speed`): the run-up at full PWM the other way into the
    turn point of the start side, which then holds the rod like an end stop (the first full-PWM push back
    stops the run-up) until ``direction * duty`` moves it, through the window to its end (or the rod
    stalls, or the time is up: a missed stroke). A rod nearer its start side than the window is first taken
    past the window at full PWM, so that the run-up is never shorter than from there."""
    geometry = drive.geometry
    start_turn = geometry.turn(direction)
    window = geometry.window(direction)
    entry_edge, exit_edge = window if direction > 0 else window[::-1]
    name = DIRECTION_NAMES[direction]
    here = await drive.read_position()
    if direction * (here - entry_edge) < 0.0:
        await drive.hold(
            direction * RUNUP_PWM, max_s=RUNUP_MAX_S, until=_past(entry_edge, direction), what="run-up"
        )
    run = await drive.hold(
        -direction * RUNUP_PWM,
        max_s=RUNUP_MAX_S,
        until=_past(start_turn, -direction),
        what=f"run-up ({name})",
    )
    if run.ended != "until":
        raise CalibrationError(
            f"the rod did not reach {start_turn:g} mm at duty {-direction * RUNUP_PWM} within "
            f"{RUNUP_MAX_S:g} s (it is at {run.last_position_mm:.2f} mm): is it free, is the supply on?"
        )
    crossed = _past(exit_edge, direction)
    stalled = _stalled(direction, duty, drive.tick_s)
    seg = await drive.hold(
        direction * duty,
        max_s=STROKE_MAX_S,
        until=lambda s: crossed(s) or stalled(s),
        stop_at=start_turn,
        what=f"speed stroke {name}",
    )
    if direction * (seg.last_position_mm - exit_edge) < 0.0:
        how = "stalled" if seg.ended == "until" else f"was short of the window's end after {STROKE_MAX_S:g} s"
        where = f"{seg.last_position_mm:.2f} mm (window {window[0]:g}..{window[1]:g} mm)"
        return StrokeMissed(direction, duty, f"{how} at {where}")
    try:
        return steady_speed(seg.t_s, seg.position_mm, direction=direction, duty_pwm=duty, window_mm=window)
    except CalibrationError as exc:
        return StrokeMissed(direction, duty, str(exc))


async def measure_speed_curve(
    drive: OpenLoopDrive,
    duties: Sequence[int],
    skipped: Sequence[int] = (),
    *,
    moving_pwm: int,
    progress: Progress | None = None,
) -> SpeedCurve:
    """Both strokes at every duty (extending first), then the rod moved back to the centre and the board
    idle and at rest. ``moving_pwm``: a gentle duty for moving the rod to and from the strokes."""
    points: list[SpeedPoint] = []
    total = 2 * len(duties)
    geometry = drive.geometry
    low_turn, high_turn = geometry.turn_mm
    if duties:
        # out of vented chambers the rod lunges at full PWM: start gently, then press on at full PWM into
        # the first run-up as every later stroke's run-out does
        await move_towards(
            drive, high_turn - RUNOUT_MM, _moving_duties(moving_pwm - MOVE_MARGIN_PWM), "warm-up"
        )
        await drive.hold(RUNUP_PWM, max_s=RUNUP_MAX_S, until=_past(high_turn, 1), what="warm-up")
    for duty in duties:
        found: dict[int, Stroke] = {}
        for direction in (1, -1):
            found[direction] = result = await stroke(drive, direction, duty)
            if progress is not None:
                name = DIRECTION_NAMES[direction]
                text = (
                    f"{result.speed_mm_s:.1f} mm/s"
                    if isinstance(result, StrokeSpeed)
                    else f"missed: {result.reason}"
                )
                step = 2 * len(points) + (1 if direction > 0 else 2)
                progress(
                    CalibrationProgress(
                        "speed", direction, step, total, f"speed {name} at duty {duty}: {text}"
                    )
                )
        points.append(SpeedPoint(duty, found[1], found[-1]))
    if duties:  # the last stroke retracts: the low turn point holds the rod while it is moved back gently
        here = await drive.read_position()
        sign = 1 if geometry.centre_mm > here else -1
        await drive.hold(
            sign * moving_pwm,
            max_s=RECENTRE_MAX_S,
            until=_past(geometry.centre_mm, sign),
            stop_at=low_turn if sign > 0 else high_turn,
            what="parking",
        )
    await vent(drive)
    return SpeedCurve(tuple(points), tuple(skipped))


async def _board_state(client: BoardClient, board: int) -> dict[str, float | int]:
    if convert.device_kind(board) is not DeviceKind.ACTUATOR:
        raise UsageError(f"0x{board:02X} is not an actuator board address")
    return dict(await client.read(board, BOARD_READS))


async def calibrate_valves(
    client: BoardClient,
    board: int = DEFAULT_ACTUATOR_ADDRESS,
    *,
    model: VelocityModel | None = None,
    duties: Sequence[int] | None = None,
    knee_command_pwm: int = DEFAULT_KNEE_COMMAND,
    progress: Progress | None = None,
) -> ValveCalibration:
    """Measure the dead zones and the speed characteristic of ``board`` and derive the knee (module doc).

    ``model``: the position model the knee matches (default eq 6); ``duties``: the duty magnitudes of the
    speed curve (default :func:`bench.calibration.speed.default_duties` of the measured dead zone; duties in
    the dead zone are skipped). Writes nothing but the open-loop commands: the board ends idle, its
    registers as they were (:func:`apply_calibration` writes the result). Refuses a board that is not
    idle (BoardNotIdle), duties outside 1..255 or a knee command outside 1..254 (UsageError) and soft
    limits too narrow for the procedure (GeometryError) before anything moves; latched faults are cleared
    first (they would refuse open loop) and said in the progress. Telemetry is set to every tick for
    ``board`` alone (the client's other streams stop) and the board is held (its watchdog fed) while it
    runs.
    """
    velocity = model or eq6_model()
    _check_arguments(duties, knee_command_pwm)
    state = await _idle_board_state(client, board)
    geometry = stroke_geometry(state["SOFT_MIN"], state["SOFT_MAX"])
    before = {k: state[k] for k in (*MEASURED_REGISTERS, *DESIGN_REGISTERS)}
    await _clear_latched_faults(client, board, int(state["FAULTS"]), progress)
    await client.configure_stream(1, [board])
    telemetry = client.telemetry(board)
    owner = "valve calibration"
    drive = OpenLoopDrive(client, board, telemetry, geometry)
    try:
        await client.claim([board], owner)
        zones, curve = await _measure(drive, duties, progress)
    finally:
        with contextlib.suppress(BenchError, OSError):
            await drive.command(None)
        await client.release([board], owner)
        telemetry.close()
    points = curve.measured()
    if not points:
        raise CalibrationError(
            "no speed stroke crossed the measuring window in both directions: is the rod free (not clamped, "
            "no load on it) and the supply pressure on?"
        )
    knee = knee_from_speed_curve(
        points,
        deadzone_pwm=zones.used_pwm,
        speed_gain_mm_s_per_pwm=velocity.speed_gain_mm_s_per_pwm,
        knee_command_pwm=knee_command_pwm,
        threshold_pwm=zones.threshold_pwm,
    )
    return ValveCalibration(
        board=board,
        deadzone=zones,
        speed=curve,
        knee=knee,
        model=velocity,
        soft_limits_mm=geometry.soft_limits_mm,
        windows_mm=(geometry.extend_window_mm, geometry.retract_window_mm),
        device_s=drive.device_s,
        travel_mm=drive.travel_mm,
        registers_before=before,
    )


def _check_arguments(duties: Sequence[int] | None, knee_command_pwm: int) -> None:
    """Refuse duties outside 1..255 and a knee command outside 1..254 (UsageError) before anything moves."""
    if duties is not None:
        try:
            speed_duties(0, duties)  # range check before anything moves
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if not 0 < knee_command_pwm < PWM_MAX:
        raise UsageError(f"the knee command must be 1..{PWM_MAX - 1}, got {knee_command_pwm}")


async def _idle_board_state(client: BoardClient, board: int) -> dict[str, float | int]:
    """The board's registers the calibration reads (:data:`BOARD_READS`), once it is known idle
    (BoardNotIdle otherwise)."""
    state = await _board_state(client, board)
    if int(state["MODE"]) != int(Mode.IDLE):
        raise BoardNotIdle(
            f"board 0x{board:02X} is in {Mode(int(state['MODE'])).name.lower()} mode: the calibration takes "
            "it over only when idle (pneumo-bench set --mode idle)"
        )
    return state


async def _clear_latched_faults(
    client: BoardClient, board: int, faults: int, progress: Progress | None
) -> None:
    """Clear the board's latched ``faults`` (they would refuse open loop) and say which in the progress."""
    if faults:
        await client.write(board, {"CLEAR_FAULTS": 0xFF})
        if progress is not None:
            progress(
                CalibrationProgress("start", 0, 0, None, f"cleared latched faults: {_fault_names(faults)}")
            )


async def _measure(
    drive: OpenLoopDrive, duties: Sequence[int] | None, progress: Progress | None
) -> tuple[DeadZones, SpeedCurve]:
    """Both dead zones (extend first: retract starts from its opening duty), then the speed curve at the
    duties outside the dead zone used, the rod moved between strokes just past both opening duties."""
    extend = await measure_deadzone(drive, 1, progress=progress)
    retract = await measure_deadzone(drive, -1, opens_at=extend.first_open_pwm, progress=progress)
    zones = DeadZones(extend, retract)
    measured, skipped = speed_duties(
        zones.used_pwm, default_duties(zones.used_pwm) if duties is None else duties
    )
    moving = min(PWM_MAX, max(extend.first_open_pwm, retract.first_open_pwm) + MOVE_MARGIN_PWM)
    curve = await measure_speed_curve(drive, measured, skipped, moving_pwm=moving, progress=progress)
    return zones, curve


async def apply_calibration(
    client: BoardClient, board: int, calibration: ValveCalibration
) -> dict[str, float]:
    """Write the calibration's registers in one atomic write (the knee's validity depends on the dead zone:
    written apart, an intermediate state could be refused), read them back and compare the raw values;
    return what was read back. Refuses a board that is not idle (BoardNotIdle); VerifyFailed on a mismatch."""
    values = calibration.registers()
    pairs = convert.raw_writes(board, values)
    mode = int((await client.read(board, ["MODE"]))["MODE"])
    if mode != int(Mode.IDLE):
        raise BoardNotIdle(f"board 0x{board:02X} is in {Mode(mode).name.lower()} mode: not writing to it")
    await client.write(board, values)
    raw = await client.read_raw(board, list(values))
    mismatches = {reg.name: (want, raw[reg.name]) for reg, want in pairs if raw[reg.name] != want}
    if mismatches:
        raise VerifyFailed(board, mismatches)
    return {k: float(v) for k, v in (await client.read(board, list(values))).items()}


# --- files ------------------------------------------------------------------------------------------------
def load_velocity_model(path: str | Path) -> VelocityModel:
    """The position model of a file: ``pneumo-bench identify``'s model.json (a position model), or a TOML
    file with a ``[gains.position]`` table of ``a`` and ``b`` (a campaign's eq 6 bank, at the board's Ts).
    ModelError naming the file and the problem."""
    source = Path(path)
    suffix = source.suffix.lower()
    if suffix == ".json":
        try:
            model = load_model(source)
        except DataError as exc:
            raise ModelError(str(exc)) from None
        if model.output_unit == "N" or model.output == "force_n":
            raise ModelError(
                f"model file {str(source)!r} is a force model ({model.output}); the knee rule needs the "
                "position model (pneumo-bench identify --model position)"
            )
        return velocity_model(model.a, model.b, model.ts, f"model file {str(source)!r}")
    if suffix == ".toml":
        try:
            with source.open("rb") as fh:
                body = tomllib.load(fh)
        except FileNotFoundError:
            raise ModelError(f"model file {str(source)!r} not found") from None
        except tomllib.TOMLDecodeError as exc:
            raise ModelError(f"model file {str(source)!r} is not valid TOML: {exc}") from None
        bank = body.get("gains", {}).get("position") if isinstance(body.get("gains"), dict) else None
        if (
            not isinstance(bank, dict)
            or not isinstance(bank.get("a"), list)
            or not isinstance(bank.get("b"), list)
        ):
            raise ModelError(
                f"model file {str(source)!r} has no [gains.position] table with lists a and b (the position "
                "bank of a campaign file, e.g. bench/campaigns/paper.toml)"
            )
        try:
            a = [float(v) for v in bank["a"]]
            b = [float(v) for v in bank["b"]]
        except (TypeError, ValueError):
            raise ModelError(
                f"model file {str(source)!r}: [gains.position] a and b must be numbers"
            ) from None
        return velocity_model(a, b, TICK_PERIOD_S, f"{str(source)!r} [gains.position]")
    raise ModelError(
        f"model file {str(source)!r}: expected a .json model file (pneumo-bench identify) or a .toml file "
        "with [gains.position]"
    )


def check_output_path(path: str | Path) -> Path:
    """A calibration file path with a known suffix (.toml or .json); UsageError otherwise."""
    target = Path(path)
    if target.suffix.lower() not in CALIBRATION_SUFFIXES:
        raise UsageError(f"calibration file {str(target)!r} must end in .toml or .json")
    if target.exists() and target.is_dir():
        raise UsageError(f"calibration file {str(target)!r} is a directory")
    return target


def save_calibration(path: str | Path, document: Mapping[str, Any]) -> Path:
    """Write a calibration mapping as TOML or JSON (by the suffix); parents created; returns the path."""
    target = check_output_path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.suffix.lower() == ".json":
        text = json_text(document)
    else:
        text = toml_text(
            document,
            f"pneumo-bench calibrate: the valve handling of board {document.get('board')}.\n"
            "[registers] holds what it writes (engineering units); the rest is the measurement behind it.",
        )
    target.write_text(text)
    return target


def load_calibration_registers(path: str | Path) -> dict[str, float]:
    """The registers of a saved calibration file, checked (for a campaign or ``set`` to apply);
    CalibrationFileError naming the file and the problem."""
    source = Path(path)
    try:
        raw = source.read_bytes()
    except FileNotFoundError:
        raise CalibrationFileError(f"calibration file {str(source)!r} not found") from None
    try:
        body = json.loads(raw) if source.suffix.lower() == ".json" else tomllib.loads(raw.decode())
    except (ValueError, UnicodeDecodeError) as exc:
        raise CalibrationFileError(f"calibration file {str(source)!r} cannot be read: {exc}") from None
    if not isinstance(body, dict):
        raise CalibrationFileError(f"calibration file {str(source)!r} does not hold a table")
    return registers_from_document(body, f"calibration file {str(source)!r}")


# --- the command ------------------------------------------------------------------------------------------
def default_output_path(board: int, now: datetime | None = None) -> Path:
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
    return Path(f"calibration-0x{board:02X}-{stamp}.toml")


@dataclass(frozen=True)
class CalibrateOptions:
    """Everything ``pneumo-bench calibrate`` is told: the board and session, the model file (None: eq 6),
    the duties (None: the default set above the measured dead zone), the knee command, whether to write the
    registers and save them in the board's non-volatile store (``save``, with ``write``), and the output
    file (None: ``calibration-<board>-<time>.toml`` in the working folder)."""

    board: int = DEFAULT_ACTUATOR_ADDRESS
    model: Path | None = None
    duties: tuple[int, ...] | None = None
    knee_command_pwm: int = DEFAULT_KNEE_COMMAND
    write: bool = True
    save: bool = True
    out: Path | None = None
    session: SessionOptions = field(default_factory=SessionOptions)


@dataclass(frozen=True)
class CalibrateResult:
    """What :func:`run_calibration` did: the calibration, the registers read back after writing them (None
    with ``write=False``), the save in the board's store (None when not asked), the file and its mapping."""

    calibration: ValveCalibration
    written: dict[str, float] | None
    path: Path
    document: dict[str, Any]
    saved: SaveResult | None = None


async def run_calibration(options: CalibrateOptions, progress: Progress | None = None) -> CalibrateResult:
    """The whole command: check the inputs (the model file, the output path, the duties) before connecting,
    measure, write and read back (unless ``write`` is off), save the registers in the board's store (unless
    ``save`` is off: then they hold until the board's next reset), save the file."""
    model = load_velocity_model(options.model) if options.model is not None else eq6_model()
    path = check_output_path(options.out or default_output_path(options.board))
    if options.duties is not None:
        try:
            speed_duties(0, options.duties)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    async with open_session(options.session) as session:
        calibration = await calibrate_valves(
            session.client,
            options.board,
            model=model,
            duties=options.duties,
            knee_command_pwm=options.knee_command_pwm,
            progress=progress,
        )
        written = saved = None
        if options.write:
            written = await apply_calibration(session.client, options.board, calibration)
            if options.save:
                saved = await save_configuration(session.client, options.board)
    document = calibration_document(
        calibration,
        created_utc=datetime.now(UTC).isoformat(timespec="seconds"),
        package_version=package_version(),
    )
    document["written"] = written is not None
    document["saved"] = saved is not None and saved.stored
    save_calibration(path, document)
    return CalibrateResult(calibration, written, path, document, saved)
