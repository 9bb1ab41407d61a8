"""The Python firmware as the oracle of the C firmware.

A firmware here is a bridge and its boards (:class:`Firmware`: :data:`PYTHON` is ``Bridge`` with ``Board``,
:data:`C` is ``CBridge`` with ``CBoard``), joined by the emulated I2C bus, so the oracle holds the whole C
firmware, bridge included, against the Python one; a mixed pair locates a difference on one side.

Open-loop replay: a scenario (host frames at given ticks) is run once in closed loop on the Python firmware
and its plant, recording every board's encoder and ADC counts per tick; then the same host frames and the
same sensor sequence are fed to both firmwares. They must put out byte-identical frames (replies and
telemetry, every field) and the same duty on every tick (:func:`open_loop_replay`); the first tick that
differs is returned, naming what differs.

Closed loop: the scenario runs on each firmware with its own plant of the same seed; the duties must stay
within 1 count tick by tick until the first divergence, which is reported (:func:`closed_loop`), and the
step responses must agree (:func:`step_metrics`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Final, Protocol

from emulator.bus.bridge import Bridge
from emulator.bus.i2cbus import BoardSlot, I2CBus
from emulator.bus.numbering import default_addresses, plant_seed
from emulator.cfirmware.board import CBoard
from emulator.cfirmware.bridge import CBridge
from emulator.firmware.board import Board
from emulator.plant import make_plant
from protocol.codec import encode
from protocol.constants import BRIDGE_ADDRESS, Mode
from protocol.messages import (
    IdentifyRequest,
    KeepAlive,
    Message,
    ReadRequest,
    StreamConfig,
    WriteRequest,
)
from protocol.registers import by_name


class _BoardFactory(Protocol):
    def __call__(self, address: int) -> Board | CBoard: ...


@dataclass(frozen=True, slots=True)
class Firmware:
    """What runs in a run: a bridge type (``Bridge`` or ``CBridge``) and a board factory."""

    name: str
    board: _BoardFactory
    bridge: type[Bridge] | type[CBridge]

    def with_board(self, board: _BoardFactory) -> Firmware:
        """The same bridge in front of other boards (a mutant, a mix of firmwares)."""
        return Firmware(f"{self.name} (boards changed)", board, self.bridge)


PYTHON: Final = Firmware("Python", Board, Bridge)
C: Final = Firmware("C", CBoard, CBridge)


def _reg(name: str) -> int:
    return by_name(name).address


@dataclass(frozen=True, slots=True)
class Scenario:
    """Host frames to send before given ticks, and how many ticks to run."""

    ticks: int
    frames: dict[int, tuple[bytes, ...]]
    boards: tuple[int, ...]


def paper_scenario(ticks_per_phase: int = 400, law: int = 1, n_boards: int = 1) -> Scenario:
    """The paper's experiments in one run per board: a position step up and down, a force step, compliance
    around the setpoint, a PRBS and a square excitation, open loop, idle; telemetry every tick and a
    KeepAlive every 20 ticks; a read of the live registers every 50."""
    boards = default_addresses(n_boards)
    frames: dict[int, list[Message]] = {}
    seq = iter(range(1, 1_000_000))

    def at(tick: int, message_for: Callable[[int], Message]) -> None:
        frames.setdefault(tick, []).append(message_for(next(seq) % 256))

    at(0, lambda s: IdentifyRequest(BRIDGE_ADDRESS, s))
    at(0, lambda s: StreamConfig(BRIDGE_ADDRESS, s, 1, boards))
    phases: list[list[tuple[int, int]]] = [
        [(_reg("CONTROL_LAW"), law), (_reg("PWM_DEADZONE"), 30)],
        [(_reg("POSITION_SETPOINT"), 15_000), (_reg("MODE"), Mode.POSITION)],
        [(_reg("POSITION_SETPOINT"), 8_000)],
        [(_reg("FORCE_SETPOINT"), 4_000), (_reg("MODE"), Mode.FORCE), (_reg("FORCE_PWM_DITHER"), 1)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("POSITION_SETPOINT"), 10_000), (_reg("MODE"), Mode.COMPLIANCE)],
        [(_reg("MODE"), Mode.IDLE)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("EXC_KIND"), 0), (_reg("MODE"), Mode.EXCITATION)],
        [(_reg("MODE"), Mode.IDLE), (_reg("EXC_KIND"), 1), (_reg("SQUARE_PERIOD"), 60)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("MODE"), Mode.EXCITATION)],
        # the excitations leave the piston at the retracted end stop: open loop drives it out
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("PWM_OPEN_LOOP"), 60), (_reg("MODE"), Mode.OPEN_LOOP)],
        [(_reg("MODE"), Mode.IDLE), (_reg("CLEAR_FAULTS"), 0xFF)],
    ]
    for index, writes in enumerate(phases):
        tick = 1 + index * ticks_per_phase if index else 0
        for board in boards:
            at(tick, lambda s, b=board, w=writes: WriteRequest(b, s, w))
    total = 1 + len(phases) * ticks_per_phase
    live = tuple(
        _reg(n) for n in ("STATUS", "FAULTS", "POSITION", "FORCE_ADC", "PWM_APPLIED", "MODE", "TICK")
    )
    for tick in range(20, total, 20):
        at(tick, lambda s: KeepAlive(BRIDGE_ADDRESS, s, boards))
    for tick in range(50, total, 50):
        for board in boards:
            at(tick, lambda s, b=board: ReadRequest(b, s, live))
    return Scenario(total, {t: tuple(encode(m) for m in ms) for t, ms in frames.items()}, boards)


class ReplayPlant:
    """A plant that plays back recorded encoder and ADC counts, one pair per tick, and keeps the duties."""

    def __init__(self, counts: Sequence[int], adc: Sequence[int], first: tuple[int, int]) -> None:
        self._counts = counts
        self._adc = adc
        self._first = first
        self.duties: list[int] = []

    @property
    def position_counts(self) -> int:
        k = len(self.duties)
        return self._first[0] if k == 0 and not self._counts else self._counts[k]

    @property
    def force_count(self) -> int:
        return self._adc[len(self.duties)]

    def step(self, duty: float) -> None:
        self.duties.append(int(duty))

    def control_mode_changed(self) -> None:
        """Nothing: the recorded sensors already hold whatever the plant did."""


@dataclass(slots=True)
class Run:
    """What a run put out: per tick, the frames sent (concatenated) and each board's duty and sensors."""

    frames: list[bytes] = field(default_factory=list)
    duties: dict[int, list[int]] = field(default_factory=dict)
    counts: dict[int, list[int]] = field(default_factory=dict)
    adc: dict[int, list[int]] = field(default_factory=dict)


class _RecordingPlant:
    """Wraps a real plant: records the counts each tick reads and the duty it gets."""

    def __init__(self, plant: object, run: Run, address: int) -> None:
        self._plant = plant
        self._counts = run.counts.setdefault(address, [])
        self._adc = run.adc.setdefault(address, [])
        self._duties = run.duties.setdefault(address, [])

    def __getattr__(self, name: str) -> object:
        return getattr(self._plant, name)

    @property
    def position_counts(self) -> int:
        return self._plant.position_counts  # type: ignore[attr-defined,no-any-return]

    @property
    def force_count(self) -> int:
        return self._plant.force_count  # type: ignore[attr-defined,no-any-return]

    def step(self, duty: float) -> None:
        self._counts.append(self._plant.position_counts)  # type: ignore[attr-defined]
        self._adc.append(self._plant.force_count)  # type: ignore[attr-defined]
        self._duties.append(int(duty))
        self._plant.step(duty)  # type: ignore[attr-defined]


def _bridge(firmware: Firmware, plants: dict[int, object]) -> Bridge | CBridge:
    slots = {a: BoardSlot(firmware.board(a), plant) for a, plant in plants.items()}  # type: ignore[arg-type]
    return firmware.bridge(I2CBus(slots))


def _drive(bridge: Bridge | CBridge, scenario: Scenario, run: Run) -> Run:
    for tick in range(scenario.ticks):
        for frame in scenario.frames.get(tick, ()):
            bridge.receive_bytes(frame)
        bridge.tick()
        run.frames.append(b"".join(bridge.take_outgoing()))
    return run


def closed_loop_run(firmware: Firmware, scenario: Scenario, seed: int, plant_kind: str = "nonlinear") -> Run:
    """The scenario on real plants (seeded as the emulator seeds them) behind ``firmware``."""
    run = Run()
    plants: dict[int, object] = {}
    for index, address in enumerate(scenario.boards):
        plant = make_plant(plant_kind, None, seed=plant_seed(seed, index))
        plants[address] = _RecordingPlant(plant, run, address)
    return _drive(_bridge(firmware, plants), scenario, run)


def replay_run(firmware: Firmware, scenario: Scenario, recording: Run) -> Run:
    """The scenario with the recorded sensor sequence in place of the plants."""
    run = Run()
    plants: dict[int, ReplayPlant] = {}
    for address in scenario.boards:
        counts, adc = recording.counts[address], recording.adc[address]
        plants[address] = ReplayPlant(counts, adc, (counts[0], adc[0]))
    _drive(_bridge(firmware, dict(plants)), scenario, run)
    for address, plant in plants.items():
        run.duties[address] = plant.duties
    return run


@dataclass(frozen=True, slots=True)
class Divergence:
    """The first tick where two runs differ, and how."""

    tick: int
    what: str

    def __str__(self) -> str:
        return f"first divergence at tick {self.tick}: {self.what}"


def open_loop_replay(
    scenario: Scenario, seed: int = 1, candidate: Firmware = C, reference: Firmware = PYTHON
) -> tuple[Divergence | None, Run, Run]:
    """Record the scenario on ``reference`` in closed loop, replay the same host frames and sensor sequence
    into ``reference`` and ``candidate``: the first tick whose frames out or duty differ (None: identical
    throughout), and both replays."""
    recording = closed_loop_run(reference, scenario, seed)
    python = replay_run(reference, scenario, recording)
    c = replay_run(candidate, scenario, recording)
    for tick in range(scenario.ticks):
        for address in scenario.boards:
            p, q = python.duties[address][tick], c.duties[address][tick]
            if p != q:
                return Divergence(tick, f"board {address:#04x} duty Python {p}, C {q}"), python, c
        if python.frames[tick] != c.frames[tick]:
            what = f"frames out Python {python.frames[tick].hex()} C {c.frames[tick].hex()}"
            return Divergence(tick, what), python, c
    return None, python, c


def closed_loop(
    scenario: Scenario, seed: int = 1, plant_kind: str = "nonlinear"
) -> tuple[Divergence | None, Run, Run]:
    """Both firmwares in closed loop on plants of the same seed; the first tick where a duty differs by more
    than 1 count (None: never), and both runs."""
    python = closed_loop_run(PYTHON, scenario, seed, plant_kind)
    c = closed_loop_run(C, scenario, seed, plant_kind)
    for tick in range(scenario.ticks):
        for address in scenario.boards:
            p, q = python.duties[address][tick], c.duties[address][tick]
            if abs(p - q) > 1:
                return Divergence(tick, f"board {address:#04x} duty Python {p}, C {q}"), python, c
    return None, python, c


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """A step response: 10-90 % rise time and 2 % settling time (ticks), steady-state error (% of step)."""

    rise_ticks: int
    settling_ticks: int
    ess_percent: float


def step_metrics(y: Sequence[int], start: int, end: int, target: float) -> StepMetrics:
    """Metrics of the response y[start:end] to a step from y[start] to ``target``."""
    window = y[start:end]
    initial = window[0]
    step = target - initial
    progress = [(v - initial) / step for v in window]
    t10 = next(i for i, p in enumerate(progress) if p >= 0.1)
    t90 = next(i for i, p in enumerate(progress) if p >= 0.9)
    band = 0.02
    settled = len(progress)
    for i in range(len(progress) - 1, -1, -1):
        if abs(progress[i] - 1.0) > band:
            break
        settled = i
    tail = window[-max(1, len(window) // 10) :]
    ess = abs(target - sum(tail) / len(tail)) / abs(step) * 100.0
    return StepMetrics(t90 - t10, settled, ess)
