"""The Python firmware as the oracle of the C firmware.

A firmware here is a bridge and its boards (:class:`Firmware`: :data:`PYTHON` is ``Bridge`` with ``Board``,
:data:`C` is ``CBridge`` with ``CBoard``), joined by the emulated I2C bus, so the oracle holds the whole C
firmware, bridge included, against the Python one; a mixed pair locates a difference on one side.

Open-loop replay: a scenario (host frames at given ticks) is run once in closed loop on the Python firmware
and its plant, recording every board's encoder and ADC counts per tick; then the same host frames and the
same sensor sequence are fed to both firmwares. They must put out byte-identical frames (replies and
telemetry, every field) and the same duty on every tick (:func:`open_loop_replay`); the first tick that
differs is returned, naming what differs.

Closed loop: the scenario runs on each firmware with its own plant of the same seed; the duties and the
frames must be identical tick by tick (the two firmwares compute the same integers,
:mod:`emulator.firmware.fixed`), and the first divergence is reported (:func:`closed_loop`).
:func:`every_scenario` gives every mode under both laws and every valve handling, the PWM dither on and
off, the non-volatile store and every safety trip.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Final, Protocol

from emulator.bus.bridge import Bridge
from emulator.bus.fixture import FixtureDevice
from emulator.bus.i2cbus import BoardSlot, I2CBus
from emulator.bus.numbering import default_addresses, plant_seed
from emulator.cfirmware.board import CBoard
from emulator.cfirmware.bridge import CBridge
from emulator.firmware.board import Board
from emulator.plant import make_plant
from protocol.codec import encode
from protocol.constants import BRIDGE_ADDRESS, FIXTURE_ADDRESS, DeviceKind, Mode, Mounting, NvCommand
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
    name: str = "scenario"


VALVE_HANDLING: Final[dict[str, dict[str, int]]] = {
    "raw": {"PWM_DEADZONE": 0, "POSITION_KNEE_COMMAND": 0, "POSITION_DEADBAND": 0},
    "dead_zone": {"PWM_DEADZONE": 30, "POSITION_KNEE_COMMAND": 0, "POSITION_DEADBAND": 0},
    "knee_deadband": {"POSITION_KNEE_COMMAND": 180, "POSITION_KNEE_PWM": 48, "PWM_DEADZONE": 41,
                      "POSITION_DEADBAND": 5},
}  # fmt: skip
"""The valve maps a closed-loop duty goes through: none, the dead zone alone, the knee with a deadband."""


class _Frames:
    """Host frames by the tick before which they are sent, each message numbered in turn."""

    def __init__(self, boards: tuple[int, ...]) -> None:
        self.boards = boards
        self.frames: dict[int, list[Message]] = {}
        self._seq = iter(range(1, 1_000_000))

    def at(self, tick: int, message_for: Callable[[int], Message]) -> None:
        self.frames.setdefault(tick, []).append(message_for(next(self._seq) % 256))

    def phases(self, phases: list[list[tuple[int, int]]], ticks_per_phase: int) -> int:
        """A WriteRequest to every board at the start of each phase; returns the ticks they take."""
        for index, writes in enumerate(phases):
            tick = 1 + index * ticks_per_phase if index else 0
            for board in self.boards:
                self.at(tick, lambda s, b=board, w=writes: WriteRequest(b, s, w))
        return 1 + len(phases) * ticks_per_phase

    def scenario(self, ticks: int, name: str) -> Scenario:
        encoded = {t: tuple(encode(m) for m in ms) for t, ms in self.frames.items()}
        return Scenario(ticks, encoded, self.boards, name)


def paper_scenario(
    ticks_per_phase: int = 400, law: int = 1, n_boards: int = 1, valves: str = "dead_zone", store: bool = True
) -> Scenario:
    """The paper's experiments in one run per board: a position step up and down, a force step with the PWM
    dither and one without, compliance around the setpoint (dithered), a PRBS and a square excitation, open
    loop, idle, then the non-volatile store saved, changed, restored and erased; with the control law
    ``law`` and the valve handling ``valves`` (:data:`VALVE_HANDLING`); telemetry every tick and a KeepAlive
    every 20 ticks; a read of the live registers every 50. ``store=False`` leaves the store's phases out (a
    board whose memory is an EEPROM takes a tick per byte to save, which a host sees in NV_SAVES)."""
    boards = default_addresses(n_boards)
    out = _Frames(boards)
    out.at(0, lambda s: IdentifyRequest(BRIDGE_ADDRESS, s))
    out.at(0, lambda s: StreamConfig(BRIDGE_ADDRESS, s, 1, boards))
    handling = [(_reg(name), value) for name, value in VALVE_HANDLING[valves].items()]
    phases: list[list[tuple[int, int]]] = [
        [(_reg("CONTROL_LAW"), law), *handling],
        [(_reg("POSITION_SETPOINT"), 15_000), (_reg("MODE"), Mode.POSITION)],
        [(_reg("POSITION_SETPOINT"), 8_000)],
        [(_reg("FORCE_SETPOINT"), 4_000), (_reg("MODE"), Mode.FORCE), (_reg("FORCE_PWM_DITHER"), 1)],
        [(_reg("FORCE_SETPOINT"), 2_500), (_reg("FORCE_PWM_DITHER"), 0)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("POSITION_SETPOINT"), 10_000), (_reg("MODE"), Mode.COMPLIANCE),
         (_reg("FORCE_PWM_DITHER"), 1)],
        [(_reg("MODE"), Mode.IDLE)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("EXC_KIND"), 0), (_reg("MODE"), Mode.EXCITATION)],
        [(_reg("MODE"), Mode.IDLE), (_reg("EXC_KIND"), 1), (_reg("SQUARE_PERIOD"), 60)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("MODE"), Mode.EXCITATION)],
        # the excitations leave the piston at the retracted end stop: open loop drives it out
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("PWM_OPEN_LOOP"), 60), (_reg("MODE"), Mode.OPEN_LOOP)],
        [(_reg("MODE"), Mode.IDLE), (_reg("CLEAR_FAULTS"), 0xFF), (_reg("NV_COMMAND"), NvCommand.SAVE)],
        [(_reg("PWM_DEADZONE"), 12), (_reg("POSITION_KNEE_COMMAND"), 0),
         (_reg("NV_COMMAND"), NvCommand.RESTORE)],
        [(_reg("NV_COMMAND"), NvCommand.ERASE)],
    ]  # fmt: skip
    if not store:
        phases = phases[:-3]
    total = out.phases(phases, ticks_per_phase)
    live = tuple(
        _reg(n)
        for n in ("STATUS", "FAULTS", "POSITION", "FORCE_ADC", "PWM_APPLIED", "MODE", "TICK", "PWM_DEADZONE",
                  "NV_STATUS", "NV_SAVES", "POSITION_KNEE_COMMAND")
    )  # fmt: skip
    for tick in range(20, total, 20):
        out.at(tick, lambda s: KeepAlive(BRIDGE_ADDRESS, s, boards))
    for tick in range(50, total, 50):
        for board in boards:
            out.at(tick, lambda s, b=board: ReadRequest(b, s, live))
    return out.scenario(total, f"{'offset_free' if law else 'paper'} law, valves {valves}")


def safety_scenario(ticks_per_phase: int = 150, n_boards: int = 1) -> Scenario:
    """Every trip in both firmwares: position mode leaving the soft stroke (the soft limit moved past the
    rod), the force limit, the host watchdog (no frame for longer than WATCHDOG_MS), and the refusals of a
    latched fault; telemetry every tick."""
    boards = default_addresses(n_boards)
    out = _Frames(boards)
    out.at(0, lambda s: StreamConfig(BRIDGE_ADDRESS, s, 1, boards))
    phases: list[list[tuple[int, int]]] = [
        [(_reg("WATCHDOG_MS"), 0), (_reg("PWM_DEADZONE"), 41)],
        [(_reg("POSITION_SETPOINT"), 10_000), (_reg("MODE"), Mode.POSITION)],
        [(_reg("SOFT_MIN"), 12_000)],  # the rod is now below the soft stroke: SOFT_LIMIT
        [(_reg("MODE"), Mode.POSITION)],  # refused: FAULT_ACTIVE
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("SOFT_MIN"), 200), (_reg("FORCE_LIMIT"), 300),
         (_reg("FORCE_SETPOINT"), 2_000), (_reg("MODE"), Mode.FORCE)],
        [(_reg("CLEAR_FAULTS"), 0xFF), (_reg("FORCE_LIMIT"), 14_000), (_reg("WATCHDOG_MS"), 200),
         (_reg("PWM_OPEN_LOOP"), 30), (_reg("MODE"), Mode.OPEN_LOOP)],
    ]  # fmt: skip
    total = out.phases(phases, ticks_per_phase)
    for tick in range(20, 1 + 5 * ticks_per_phase, 20):  # no KeepAlive in the last phase: the watchdog trips
        out.at(tick, lambda s: KeepAlive(BRIDGE_ADDRESS, s, boards))
    return out.scenario(total, "safety")


def dither_scenario(hold_ticks: int = 300, cycles: int = 3) -> Scenario:
    """The force loop with the PWM dither held long, as the paper's force multistep runs it: the rod moved
    to 30 mm and clamped by the fixture, then force setpoints 30, 60, 90, 45, 75, 15 N held ``hold_ticks``
    each, ``cycles`` times over. The dither's carried residual sums the commands of the whole run, so this
    is where two firmwares whose commands differ in their last bits part (docs/firmware.md, Arithmetic)."""
    board = default_addresses(1)
    out = _Frames(board)
    at = out.at
    at(0, lambda s: StreamConfig(BRIDGE_ADDRESS, s, 1, board))
    settings = [("WATCHDOG_MS", 0), ("PWM_DEADZONE", 41), ("POSITION_KNEE_COMMAND", 180),
                ("POSITION_KNEE_PWM", 48), ("POSITION_DEADBAND", 5), ("FORCE_PWM_DITHER", 1),
                ("POSITION_SETPOINT", 3_000), ("MODE", int(Mode.POSITION))]  # fmt: skip
    at(0, lambda s: WriteRequest(board[0], s, [(_reg(n), v) for n, v in settings]))
    at(300, lambda s: WriteRequest(board[0], s, [(_reg("MODE"), int(Mode.IDLE))]))
    at(301, lambda s: WriteRequest(FIXTURE_ADDRESS, s, [(by_name("CLAMP", DeviceKind.FIXTURE).address, 1)]))
    at(
        302,
        lambda s: WriteRequest(board[0], s, [(_reg("FORCE_SETPOINT"), 0), (_reg("MODE"), int(Mode.FORCE))]),
    )
    tick = 400
    for level in (30, 60, 90, 45, 75, 15) * cycles:
        at(tick, lambda s, v=level: WriteRequest(board[0], s, [(_reg("FORCE_SETPOINT"), v * 100)]))
        tick += hold_ticks
    return out.scenario(tick, "dither held")


def every_scenario(ticks_per_phase: int = 300, n_boards: int = 1) -> list[Scenario]:
    """Every mode under both laws and every valve handling (dither on and off), every trip, and the force
    loop's dither held for a whole multistep."""
    return [
        *(
            paper_scenario(ticks_per_phase, law, n_boards, valves)
            for law in (0, 1)
            for valves in VALVE_HANDLING
        ),
        safety_scenario(ticks_per_phase // 2, n_boards),
        dither_scenario(),
    ]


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

    mounting = Mounting.HORIZONTAL

    def set_clamped(self, clamped: bool) -> None:
        """Nothing: the recording already holds the clamped rod (the fixture's hands)."""

    def set_payload_kg(self, mass_kg: float) -> None:
        """Nothing (as :meth:`set_clamped`)."""

    def set_supply_pa(self, supply_pa: float) -> None:
        """Nothing (as :meth:`set_clamped`)."""

    def reset(self) -> None:
        """Nothing (as :meth:`set_clamped`)."""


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
    """The firmware's bridge and boards on the plants, with the simulation fixture (the clamp, the mass)."""
    slots = {a: BoardSlot(firmware.board(a), plant) for a, plant in plants.items()}  # type: ignore[arg-type]
    boards = {a: slot.firmware for a, slot in slots.items()}
    return firmware.bridge(I2CBus(slots, FixtureDevice(plants, boards=boards)))  # type: ignore[arg-type]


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
    """Both firmwares in closed loop on plants of the same seed; the first tick where a duty or the frames
    out differ at all (None: never), and both runs. The firmwares compute the same integers
    (:mod:`emulator.firmware.fixed`), so the plants see the same duties and the loops stay identical."""
    python = closed_loop_run(PYTHON, scenario, seed, plant_kind)
    c = closed_loop_run(C, scenario, seed, plant_kind)
    for tick in range(scenario.ticks):
        for address in scenario.boards:
            p, q = python.duties[address][tick], c.duties[address][tick]
            if p != q:
                return Divergence(tick, f"board {address:#04x} duty Python {p}, C {q}"), python, c
        if python.frames[tick] != c.frames[tick]:
            what = f"frames out Python {python.frames[tick].hex()} C {c.frames[tick].hex()}"
            return Divergence(tick, what), python, c
    return None, python, c
