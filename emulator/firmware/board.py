"""One actuator board: host requests, the mode machine and the control tick, as the PSoC firmware runs them.

The I/O layer calls :meth:`Board.tick` once per device tick Ts = 0.01 s with the board's plant, and
:meth:`Board.handle` for each host request addressed to the board (between ticks). Everything is synchronous
and deterministic; time is counted in ticks only. :meth:`Board.fw_tick` is the firmware's tick itself, as a C
firmware has it: encoder count and force ADC count in, signed PWM duty out; ``tick`` reads the plant's
sensors into it and steps the plant with the duty.

Where things are:

- :mod:`emulator.firmware.registers`: the register file (raw integers, the table's access and range checks);
- :mod:`emulator.firmware.rules`: what else a write may be refused for;
- :mod:`emulator.firmware.settings`: the registers decoded for the tick, once per accepted write (and how to
  add a register);
- :mod:`emulator.firmware.modes`: one object per control mode (bumpless entry, the duty);
- :mod:`emulator.firmware.safety`: watchdog, force and soft limits, sensor checks, stall detection.

One tick, in order:

1. Sensors: encoder counts (0.01 mm) -> position in mm; force ADC count n_p -> force in N by eq (40).
2. Safety: while a mode is active, the host watchdog, the force limit and the sensor plausibility checks; a
   trip latches its FAULTS bit and forces idle (valves closed) at once.
3. A pending mode change takes effect: the new mode is entered bumplessly on the fresh sample.
4. The mode's duty (:mod:`emulator.firmware.modes`).
5. Soft stroke limits: outside [SOFT_MIN, SOFT_MAX] a duty driving further outwards latches SOFT_LIMIT and
   forces idle (a duty back towards the stroke is allowed, so the rod can be brought back); in position
   mode, leaving the soft stroke on either side latches it whatever the duty, once the rod has been inside
   since the mode started (:func:`emulator.firmware.safety.soft_limit_left`).
6. Status bits; the duty goes to the valves (``plant.step``). No dict, list or object is built on this path
   (tests/firmware/test_fw_allocation.py).

Register writes (:meth:`Board.write`) are atomic: checked whole (:mod:`emulator.firmware.rules`), then
stored and decoded (:class:`emulator.firmware.settings.BoardSettings`). A MODE write takes effect at the
next tick (idle at once); writing the mode already running changes nothing. CLEAR_FAULTS clears the latched
faults of its mask. NV_COMMAND (idle only) saves the persistent registers into the non-volatile store,
restores them from it or erases it (:mod:`emulator.firmware.store`), after the write's other registers are
stored; every :meth:`Board.reset` (the fixture's RESET, power-up) restores them.

``ideal_io=True`` is a verification configuration (not hardware): the board reads the plant's true position
and force instead of the quantised sensors and sends the unrounded duty, so the loop is exactly the linear
design and can be compared with a python-control simulation to 1e-6 (tests/firmware).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Final

from emulator.firmware import i2c_slave, store
from emulator.firmware.actuation import round_pwm
from emulator.firmware.excitation import square_valid
from emulator.firmware.modes import MODE_TYPES, ControlMode, Sensors
from emulator.firmware.registers import BOARD_ID_BASE, RegisterFile, RegisterIssue
from emulator.firmware.rules import check_write
from emulator.firmware.safety import (
    StallDetector,
    Watchdog,
    force_limit_exceeded,
    sensor_fault,
    soft_limit_left,
    soft_limit_violated,
)
from emulator.firmware.settings import BoardSettings
from emulator.firmware.store import NvMemory
from emulator.plant.base import Plant
from protocol import i2c
from protocol.constants import (
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    POSITION_COUNT_MM,
    DeviceKind,
    ErrorCode,
    FaultBit,
    FirmwareTarget,
    Mode,
    NvCommand,
    StatusBit,
)
from protocol.firmware import BOARD_CAPABILITIES, force_e4
from protocol.messages import (
    BoardSample,
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    ReadReply,
    ReadRequest,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name
from protocol.values import force_count_to_n

_KIND = DeviceKind.ACTUATOR


def _address(name: str) -> int:
    return by_name(name, _KIND).address


# The registers the board handles itself: two commands of a write, and what it reports (read-only).
R_MODE: Final = _address("MODE")
R_CLEAR_FAULTS: Final = _address("CLEAR_FAULTS")
R_NV_COMMAND: Final = _address("NV_COMMAND")
R_WATCHDOG_MS: Final = _address("WATCHDOG_MS")
R_TICK: Final = _address("TICK")
R_LAST_LATENESS: Final = _address("LAST_TICK_LATENESS_US")
R_MAX_LATENESS: Final = _address("MAX_TICK_LATENESS_US")
R_STATUS: Final = _address("STATUS")
R_FAULTS: Final = _address("FAULTS")
R_POSITION: Final = _address("POSITION")
R_FORCE_ADC: Final = _address("FORCE_ADC")
R_PWM_APPLIED: Final = _address("PWM_APPLIED")

_I16_MIN, _I16_MAX = -0x8000, 0x7FFF
_U32_MASK = 0xFFFF_FFFF
IDLE: Final = int(Mode.IDLE)
_POSITION: Final = int(Mode.POSITION)

# status and fault bits as plain ints: IntFlag arithmetic is slow on the tick path
_F_FORCE_LIMIT = int(FaultBit.FORCE_LIMIT)
_F_OVERRUN = int(FaultBit.OVERRUN)
_F_SENSOR = int(FaultBit.SENSOR)
_F_SOFT_LIMIT = int(FaultBit.SOFT_LIMIT)
_F_WATCHDOG = int(FaultBit.WATCHDOG)
_S_AT_SOFT_LIMIT = int(StatusBit.AT_SOFT_LIMIT)
_S_FAULT_ACTIVE = int(StatusBit.FAULT_ACTIVE)
_S_PWM_SATURATED = int(StatusBit.PWM_SATURATED)
_S_RUNNING = int(StatusBit.RUNNING)
_S_STALLED = int(StatusBit.STALLED)
_S_WATCHDOG_ARMED = int(StatusBit.WATCHDOG_ARMED)


class Board:
    """One emulated actuator board at I2C ``address`` (see the module doc for the tick and the writes).

    ``board_id`` defaults to BOARD_ID_BASE + address; ``registers`` overrides register defaults by name (raw
    values, range-checked), e.g. {"PWM_DEADZONE": 41}: they are this build's defaults, which a reset
    leaves where the store holds nothing. ``memory`` is the board's non-volatile memory (default: blank;
    :mod:`emulator.firmware.store`): every reset restores the persistent registers saved in it.
    ``build`` is the FIRMWARE_BUILD the board reports (the builder passes the hash of the sources).
    """

    __slots__ = (
        "_have_sample",
        "_ideal",
        "_last_counts",
        "_pending_entry",
        "_sensors",
        "_soft_inside",
        "_stall",
        "_true_force_n",
        "_true_position_mm",
        "_watchdog",
        "address",
        "duty",
        "faults",
        "force_count",
        "force_n",
        "memory",
        "mode",
        "modes",
        "position_counts",
        "position_mm",
        "pwm_applied",
        "regs",
        "setpoint_report",
        "settings",
        "status",
        "tick_count",
    )

    def __init__(
        self,
        address: int,
        *,
        board_id: int | None = None,
        registers: Mapping[str, int] | None = None,
        ideal_io: bool = False,
        memory: NvMemory | None = None,
        build: int = 0,
    ) -> None:
        self.address = address
        self._ideal = ideal_io
        self.memory = memory if memory is not None else NvMemory()
        self.regs = RegisterFile(_KIND, registers)
        self.regs.set_identity(
            BOARD_ID_BASE + address if board_id is None else board_id,
            BOARD_CAPABILITIES,
            FirmwareTarget.PYTHON,
            build,
        )
        self.settings = BoardSettings(self.regs, quantised=not ideal_io)
        s = self.settings
        if not square_valid(s.square_period_ticks, s.square_high_ticks):
            raise ValueError(
                f"registers: SQUARE_HIGH_TICKS {s.square_high_ticks} must be < SQUARE_PERIOD "
                f"{s.square_period_ticks} (0 = half)"
            )
        self.modes: tuple[ControlMode, ...] = tuple(mode_type(self.settings) for mode_type in MODE_TYPES)
        """The control modes, indexed by MODE."""
        self._watchdog = Watchdog(0)
        self._stall = StallDetector()
        self._sensors = Sensors()
        self.tick_count = 0
        self.reset()

    def reset(self) -> None:
        """Return to the power-up state: the persistent registers restored from the non-volatile store
        (where it holds a valid image; else this build's defaults), every other register to its default,
        faults cleared, idle, controllers, generators, watchdog and stall counts at rest, no sample read yet
        (call :meth:`observe` as at power-up). Backs the fixture's RESET.

        What the device clock owns is kept: the tick count (TICK, and the tick a WriteReply carries, run on
        with the device's time) and the tick lateness registers.
        """
        regs = self.regs
        last_lateness, max_lateness = regs.raw(R_LAST_LATENESS), regs.raw(R_MAX_LATENESS)
        regs.reset()
        store.load(regs, self.memory)
        regs.set_raw(R_LAST_LATENESS, last_lateness)
        regs.set_raw(R_MAX_LATENESS, max_lateness)
        self.mode = IDLE
        regs.set_raw(R_MODE, IDLE)
        self._pending_entry = False
        self.faults = 0
        self.status = 0
        self.position_counts = 0
        self.position_mm = 0.0
        self.force_count = 0
        self.force_n = 0.0
        self.duty: float = 0
        self.pwm_applied = 0
        self.setpoint_report = 0
        self._have_sample = False
        self._soft_inside = False
        self._last_counts = 0
        self._true_position_mm = self._true_force_n = 0.0
        self._sensors.clear()
        self._stall.reset()
        self._watchdog.configure(0)
        for mode in self.modes:
            mode.reset()
        self._load_settings()

    def _load_settings(self) -> None:
        """Decode the registers for the tick (after every accepted write, never per tick)."""
        self.settings.decode(self.regs)
        for mode in self.modes:
            mode.configure()
        self._watchdog.timeout_ticks = self.settings.watchdog_ticks

    # -- host requests ---------------------------------------------------------------------------------------
    def handle(
        self, request: IdentifyRequest | ReadRequest | WriteRequest
    ) -> IdentifyReply | ReadReply | WriteReply | ErrorReply:
        """Answer one host request addressed to this board (the reply echoes its address and seq)."""
        if isinstance(request, ReadRequest):
            issue = self.regs.check_read(request.registers)
            if issue is not None:
                return ErrorReply(self.address, request.seq, issue[0], issue[1])
            self._refresh_live_registers()
            return ReadReply(self.address, request.seq, self.regs.read(request.registers))
        if isinstance(request, WriteRequest):
            issue = self.write(request.writes)
            if issue is not None:
                return ErrorReply(self.address, request.seq, issue[0], issue[1])
            return WriteReply(self.address, request.seq, self.tick_count & _U32_MASK)
        if isinstance(request, IdentifyRequest):
            return self.identify(request.seq)
        return ErrorReply(self.address, getattr(request, "seq", 0), ErrorCode.UNKNOWN_MESSAGE)

    def identify(self, seq: int) -> IdentifyReply:
        """The IdentifyReply of this board."""
        return self.regs.identify_reply(self.address, seq)

    def read_raw(self, address: int) -> int:
        """The raw value a host read of ``address`` returns now (for the bridge and tests; no checks)."""
        self._refresh_live_registers()
        return self.regs.raw(address)

    def check_write(self, pairs: Sequence[tuple[int, int]]) -> RegisterIssue | None:
        """Why the write would be refused (code, register), or None; changes nothing."""
        return check_write(self.regs, pairs, self.mode, self.faults)

    def write(self, pairs: Sequence[tuple[int, int]]) -> RegisterIssue | None:
        """Apply a host write atomically: all pairs, or (returning the refusal) none."""
        issue = self.check_write(pairs)
        if issue is not None:
            return issue
        mode_request = None
        nv_command = None
        stored = []
        for address, raw in pairs:
            if address == R_MODE:
                mode_request = raw
            elif address == R_CLEAR_FAULTS:
                self.faults &= ~raw
            elif address == R_NV_COMMAND:
                nv_command = raw
            else:
                stored.append((address, raw))
        self.regs.apply(stored)
        if nv_command is not None:  # after the write's own values: one write can set and save them
            self._nv(nv_command)
        self._load_settings()
        if any(address == R_WATCHDOG_MS for address, _ in stored):
            self._watchdog.configure(self.regs.raw(R_WATCHDOG_MS))  # a new timeout restarts the count
        if mode_request is not None and mode_request != self.mode:
            self._request_mode(mode_request)
        return None

    def _nv(self, command: int) -> None:
        if command == NvCommand.SAVE:
            store.save(self.regs, self.memory)
        elif command == NvCommand.RESTORE:
            store.load(self.regs, self.memory)
        elif command == NvCommand.ERASE:
            store.erase(self.regs, self.memory)

    def feed_watchdog(self) -> None:
        """A valid host frame reached the bus (the bridge calls this for every valid frame)."""
        self._watchdog.feed()

    def set_tick_lateness(self, last_us: int, max_us: int, overrun: bool) -> None:
        """The device clock's lateness of the last tick and the largest so far (us, wall clock).

        ``overrun`` (the bridge decides: real time and more than one tick period late) latches OVERRUN, a
        warning fault: it is reported in FAULTS until cleared but, unlike the safety faults, neither forces
        idle nor blocks active modes (the emulated plant is stepped per tick, so a late tick changes no
        physics).
        """
        self.regs.set_raw(R_LAST_LATENESS, min(max(last_us, 0), _U32_MASK))
        self.regs.set_raw(R_MAX_LATENESS, min(max(max_us, 0), _U32_MASK))
        if overrun:
            self.faults |= _F_OVERRUN

    def safe_shutdown(self) -> None:
        """Force idle now (valves closed from the next tick); no fault is latched."""
        self._go_idle()

    # -- the mode machine ------------------------------------------------------------------------------------
    def _request_mode(self, mode: int) -> None:
        self.mode = mode
        self.regs.set_raw(R_MODE, mode)
        if mode == IDLE:
            self._go_idle()
        else:
            self._pending_entry = True

    def _go_idle(self) -> None:
        self.mode = IDLE
        self.regs.set_raw(R_MODE, IDLE)
        self._pending_entry = False

    def _trip(self, fault: int) -> None:
        self.faults |= fault
        self._go_idle()

    # -- sensors and the control tick ------------------------------------------------------------------------
    def observe(self, plant: Plant) -> None:
        """Read the sensors into the live registers without running the control law or the valves (the bridge
        calls it once at power-up, so POSITION and FORCE_ADC are real before the first tick)."""
        self.position_counts = plant.position_counts
        self.force_count = plant.force_count
        self.position_mm = plant.position_mm if self._ideal else self.position_counts * POSITION_COUNT_MM
        self.force_n = plant.force_n if self._ideal else force_count_to_n(self.force_count)
        self._last_counts = self.position_counts
        self._have_sample = True

    def tick(self, plant: Plant) -> None:
        """Run one sample Ts on ``plant``: its sensors into :meth:`fw_tick`, the duty to its valves."""
        if self._ideal:
            self._true_position_mm = plant.position_mm
            self._true_force_n = plant.force_n
        plant.step(self.fw_tick(plant.position_counts, plant.force_count))

    def fw_tick(self, counts: int, adc: int) -> float:
        """The firmware's tick: encoder ``counts`` and force ADC count ``adc`` in, the signed duty for the
        valves out (a whole PWM count, -PWM_LIMIT..PWM_LIMIT, unless ``ideal_io``); the steps of the module
        doc."""
        # 1. sensors
        if self._ideal:
            position_mm = self._true_position_mm
            force_n = self._true_force_n
        else:
            position_mm = counts * POSITION_COUNT_MM
            force_n = FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * adc  # protocol.values.force_count_to_n, inline
        self.position_counts = counts
        self.position_mm = position_mm
        self.force_count = adc
        self.force_n = force_n
        sensors = self._sensors
        sensors.counts = counts
        sensors.adc = adc
        sensors.position_mm = position_mm
        sensors.force_n = force_n
        s = self.settings

        # 2. safety, then 3. a pending mode change (only on a sample that tripped nothing)
        sensor_bad = self._have_sample and sensor_fault(counts, self._last_counts, adc)
        if sensor_bad:
            self.faults |= _F_SENSOR
        if self.mode != IDLE:
            trip = _F_WATCHDOG if self._watchdog.tick(True) else 0
            if force_limit_exceeded(force_e4(adc), s.force_limit_raw):
                trip |= _F_FORCE_LIMIT
            if sensor_bad:
                trip |= _F_SENSOR
            if trip:
                self._trip(trip)
            elif self._pending_entry:
                self._pending_entry = False
                self._soft_inside = False
                self.modes[self.mode].enter(sensors, self.duty)
        else:
            self._watchdog.tick(False)

        # 4. the mode's duty, 5. unless it drives the rod further out beyond a soft limit
        mode = self.mode
        active = self.modes[mode]
        duty = active.duty(sensors)
        at_soft_limit = counts < s.soft_min_counts or counts > s.soft_max_counts
        if (
            at_soft_limit
            and mode != IDLE
            and (
                (mode == _POSITION and soft_limit_left(self._soft_inside, at_soft_limit))
                or soft_limit_violated(counts, duty, s.soft_min_counts, s.soft_max_counts)
            )
        ):
            self._trip(_F_SOFT_LIMIT)
            mode = IDLE
            active = self.modes[IDLE]
            duty = 0
        self._soft_inside = mode == _POSITION and (self._soft_inside or not at_soft_limit)

        self._report(mode, active, counts, duty, at_soft_limit)
        return duty

    def _report(self, mode: int, active: ControlMode, counts: int, duty: float, at_soft_limit: bool) -> None:
        """Step 6 of the tick: what it reports, the telemetry fields and STATUS."""
        self.duty = duty
        # the duty is already a whole count unless ideal_io (typed float for that case)
        self.pwm_applied = round_pwm(duty) if self._ideal else duty  # type: ignore[assignment]
        self.setpoint_report = active.setpoint
        self._last_counts = counts
        self._have_sample = True
        status = active.status
        if mode != IDLE:
            status |= _S_RUNNING
            if self._watchdog.timeout_ticks:
                status |= _S_WATCHDOG_ARMED
        if active.saturated:
            status |= _S_PWM_SATURATED
        if at_soft_limit:
            status |= _S_AT_SOFT_LIMIT
        if self._stall.update(counts, duty, self.settings.deadzone_pwm):
            status |= _S_STALLED
        if self.faults:
            status |= _S_FAULT_ACTIVE
        self.status = status
        self.tick_count += 1

    # -- telemetry and read-back -----------------------------------------------------------------------------
    def sample(self) -> BoardSample:
        """This board's telemetry sample of the last tick (built on demand, when the stream is due).

        setpoint: position mode -> counts (after the soft-limit clamp); force mode -> 0.01 N; compliance ->
        the inner force reference r_F in 0.01 N; open loop / excitation -> the duty; idle -> 0.
        """
        counts = self.position_counts
        return BoardSample(
            self.address,
            _I16_MIN if counts < _I16_MIN else _I16_MAX if counts > _I16_MAX else counts,
            self.force_count,
            self.pwm_applied,
            self.setpoint_report,
            self.mode,
            self.status,
            self.faults,
        )

    def sample_answer(self) -> bytes:
        """The I2C answer to SAMPLE: the sample of :meth:`sample` as the bridge copies it into Telemetry."""
        counts = self.position_counts
        return i2c.sample_answer(
            self.address,
            _I16_MIN if counts < _I16_MIN else _I16_MAX if counts > _I16_MAX else counts,
            self.force_count,
            self.pwm_applied,
            self.setpoint_report,
            self.mode,
            self.status,
            self.faults,
        )

    # -- the I2C bus (protocol.i2c; emulator.firmware.i2c_slave) ------------------------------------------
    def i2c_transfer(self, tx: bytes) -> bytes:
        """Answer one I2C transaction the bridge addressed to this board."""
        return i2c_slave.transfer(self, tx)

    def i2c_general_call(self, data: bytes) -> bool:
        """Take one general call; True when a control period is due now (the caller runs :meth:`tick`)."""
        return i2c_slave.general_call(self, data)

    def _refresh_live_registers(self) -> None:
        regs = self.regs
        regs.set_raw(R_TICK, self.tick_count & _U32_MASK)
        status = self.status & ~_S_FAULT_ACTIVE
        regs.set_raw(R_STATUS, status | _S_FAULT_ACTIVE if self.faults else status)
        regs.set_raw(R_FAULTS, self.faults)
        counts = self.position_counts
        regs.set_raw(R_POSITION, _I16_MIN if counts < _I16_MIN else _I16_MAX if counts > _I16_MAX else counts)
        regs.set_raw(R_FORCE_ADC, self.force_count)
        regs.set_raw(R_PWM_APPLIED, self.pwm_applied)
        regs.set_raw(R_MODE, self.mode)
