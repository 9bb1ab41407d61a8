"""One actuator board: register file, modes, safety and the control tick, as the PSoC firmware runs them.

The I/O layer calls :meth:`Board.tick` once per device tick Ts = 0.01 s with the board's plant, and
:meth:`Board.handle` for each host request addressed to the board (between ticks). Everything is synchronous
and deterministic; time is counted in ticks only.

One tick, in order:

1. Sensors: encoder counts (0.01 mm) -> position in mm; force ADC count n_p -> force in N by eq (40).
2. Safety (:mod:`emulator.firmware.safety`): while a mode is active, the host watchdog, the force limit and
   the sensor plausibility checks; a trip latches its FAULTS bit and forces idle (valves closed) at once.
3. A pending mode change takes effect: the new mode's controller is initialised bumplessly on the fresh
   sample (:meth:`emulator.firmware.pfc.PfcController.reset`, the compliance integrator so that r_F equals the
   measured force), from the command u_prev that reproduces the duty the valves had.
4. The mode's law: idle -> 0; open loop -> PWM_OPEN_LOOP; excitation -> the generator; position / force PFC-O
   on their banks; compliance -> eq (41)-(42) then the force PFC-O on the COMPLIANCE bank.
   Closed-loop commands are clamped to the command limit, rounded to whole PWM counts, fed to the
   observer/model (the saturated controller output, BEFORE the dead-zone mapping), then mapped through the
   dead-zone compensation and rounded again: that duty is what the valves get and what telemetry reports.
   Open-loop and excitation duties are only clamped to +-PWM_LIMIT (raw: identification sees the raw valve).
   Position mode adds two valve-handling details (:mod:`emulator.firmware.actuation`): the command is 0 while
   the error is within POSITION_DEADBAND, and the duty goes through the valve characteristic inverse
   (POSITION_KNEE_COMMAND / POSITION_KNEE_PWM) instead of the plain dead-zone map; both off by default.
   The force loop (force and compliance modes) may round its command with error feedback instead
   (FORCE_PWM_DITHER: the rounding residual is carried to the next tick, so the mean applied command equals
   the law's; :func:`emulator.firmware.actuation.dither_round`); off by default.
5. Soft stroke limits: outside [SOFT_MIN, SOFT_MAX] a duty driving further outwards latches SOFT_LIMIT and
   forces idle (a duty back towards the stroke is allowed, so the rod can be brought back). Position
   setpoints (and the compliance target) are clamped to the soft limits.
6. ``plant.step(duty)``; status bits updated. No dict, list or object is built on this path.

Register writes (:meth:`Board.write`) are atomic: the register file checks access and range
(UNKNOWN_REGISTER, READ_ONLY, OUT_OF_RANGE, BAD_VALUE for a repeated register, WRONG_MODE for the idle-only
gain banks and CONTROL_LAW outside idle), then the board's own rules (FAULT_ACTIVE for an active MODE while
a safety fault is latched - after the CLEAR_FAULTS of the same write; BAD_VALUE for SOFT_MIN > SOFT_MAX,
SQUARE_HIGH_TICKS >= SQUARE_PERIOD (naming SQUARE_HIGH_TICKS when it is written, else SQUARE_PERIOD) or a
PRBS seed that is zero in the low PRBS_BITS bits when entering excitation); only then is anything stored,
and the derived floats (setpoints, limits, gain banks) are decoded once, there, not per tick. A MODE write
takes effect at the next tick; writing the mode already running changes nothing.

``ideal_io=True`` is a verification configuration (not hardware): the board reads the plant's true position
and force instead of the quantised sensors and sends the unrounded duty, so the loop is exactly the linear
design and can be compared with a python-control simulation to 1e-6 (tests/firmware).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from emulator.firmware.actuation import (
    clamp,
    command_limit,
    deadzone_map,
    deadzone_unmap,
    dither_round,
    in_deadband,
    knee_command_limit,
    knee_map,
    knee_unmap,
    round_pwm,
)
from emulator.firmware.banks import bank_addresses, decode_bank
from emulator.firmware.compliance import ComplianceLaw
from emulator.firmware.excitation import PrbsGenerator, SquareGenerator, square_valid
from emulator.firmware.pfc import PfcController
from emulator.firmware.registers import BOARD_ID_BASE, RegisterFile, RegisterIssue
from emulator.firmware.rules import check_write
from emulator.firmware.safety import (
    StallDetector,
    Watchdog,
    force_limit_exceeded,
    sensor_fault,
    soft_limit_violated,
    watchdog_ticks,
)
from emulator.plant.base import Plant
from protocol.constants import (
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    POSITION_COUNT_MM,
    TICK_PERIOD_S,
    Capability,
    ControlLaw,
    DeviceKind,
    ErrorCode,
    ExcitationKind,
    FaultBit,
    Mode,
    StatusBit,
)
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

_KIND = DeviceKind.ACTUATOR


def _address(name: str) -> int:
    return by_name(name, _KIND).address


# register addresses, resolved once from the protocol's table
R_TICK = _address("TICK")
R_LAST_LATENESS = _address("LAST_TICK_LATENESS_US")
R_MAX_LATENESS = _address("MAX_TICK_LATENESS_US")
R_MODE = _address("MODE")
R_CONTROL_LAW = _address("CONTROL_LAW")
R_PWM_OPEN_LOOP = _address("PWM_OPEN_LOOP")
R_POSITION_SETPOINT = _address("POSITION_SETPOINT")
R_FORCE_SETPOINT = _address("FORCE_SETPOINT")
R_KS = _address("KS")
R_KI = _address("KI")
R_I_LIMIT = _address("COMPLIANCE_I_LIMIT")
R_PWM_LIMIT = _address("PWM_LIMIT")
R_PWM_DEADZONE = _address("PWM_DEADZONE")
R_POSITION_DEADBAND = _address("POSITION_DEADBAND")
R_KNEE_COMMAND = _address("POSITION_KNEE_COMMAND")
R_KNEE_PWM = _address("POSITION_KNEE_PWM")
R_FORCE_DITHER = _address("FORCE_PWM_DITHER")
R_EXC_KIND = _address("EXC_KIND")
R_PRBS_SEED = _address("PRBS_SEED")
R_PRBS_BITS = _address("PRBS_BITS")
R_PRBS_HOLD = _address("PRBS_HOLD")
R_PRBS_AMPLITUDE = _address("PRBS_AMPLITUDE")
R_PRBS_OFFSET = _address("PRBS_OFFSET")
R_SQUARE_PERIOD = _address("SQUARE_PERIOD")
R_SQUARE_AMPLITUDE = _address("SQUARE_AMPLITUDE")
R_SQUARE_OFFSET = _address("SQUARE_OFFSET")
R_SQUARE_HIGH_TICKS = _address("SQUARE_HIGH_TICKS")
R_WATCHDOG_MS = _address("WATCHDOG_MS")
R_SOFT_MIN = _address("SOFT_MIN")
R_SOFT_MAX = _address("SOFT_MAX")
R_FORCE_LIMIT = _address("FORCE_LIMIT")
R_STATUS = _address("STATUS")
R_FAULTS = _address("FAULTS")
R_CLEAR_FAULTS = _address("CLEAR_FAULTS")
R_POSITION = _address("POSITION")
R_FORCE_ADC = _address("FORCE_ADC")
R_PWM_APPLIED = _address("PWM_APPLIED")

_BANK_PREFIXES = ("POSITION", "FORCE", "COMPLIANCE")
_BANK_OF = {address: prefix for prefix in _BANK_PREFIXES for address in bank_addresses(prefix)}
_FORCE_UNIT_N = by_name("FORCE_SETPOINT", _KIND).scale
_FORCE_REFERENCE_MAX_N = by_name("FORCE_SETPOINT", _KIND).maximum * _FORCE_UNIT_N
"""Bound on the compliance force reference when FORCE_LIMIT is 0 (force supervision off)."""
_I16_MIN, _I16_MAX = -0x8000, 0x7FFF
_U32_MASK = 0xFFFF_FFFF

IDLE = int(Mode.IDLE)
OPEN_LOOP = int(Mode.OPEN_LOOP)
POSITION = int(Mode.POSITION)
FORCE = int(Mode.FORCE)
COMPLIANCE = int(Mode.COMPLIANCE)
EXCITATION = int(Mode.EXCITATION)
_CLOSED_LOOP = frozenset({POSITION, FORCE, COMPLIANCE})
_RAW_DUTY = frozenset({OPEN_LOOP, EXCITATION})

BOARD_CAPABILITIES = (
    Capability.POSITION_PFC
    | Capability.FORCE_PFC
    | Capability.COMPLIANCE
    | Capability.EXCITATION
    | Capability.OFFSET_FREE
    | Capability.SIMULATED
)
"""What an emulated actuator board announces in IdentifyReply / CAPABILITIES."""

# status and fault bits as plain ints: IntFlag arithmetic is slow on the tick path
_F_FORCE_LIMIT = int(FaultBit.FORCE_LIMIT)
_F_OVERRUN = int(FaultBit.OVERRUN)
_F_SENSOR = int(FaultBit.SENSOR)
_F_SOFT_LIMIT = int(FaultBit.SOFT_LIMIT)
_F_WATCHDOG = int(FaultBit.WATCHDOG)
_S_AT_SOFT_LIMIT = int(StatusBit.AT_SOFT_LIMIT)
_S_FAULT_ACTIVE = int(StatusBit.FAULT_ACTIVE)
_S_INTEGRATOR_CLAMPED = int(StatusBit.INTEGRATOR_CLAMPED)
_S_PWM_SATURATED = int(StatusBit.PWM_SATURATED)
_S_RUNNING = int(StatusBit.RUNNING)
_S_STALLED = int(StatusBit.STALLED)
_S_WATCHDOG_ARMED = int(StatusBit.WATCHDOG_ARMED)


class Board:
    """One emulated actuator board at I2C ``address`` (see the module doc for the tick and the write rules).

    ``board_id`` defaults to BOARD_ID_BASE + address; ``registers`` overrides register defaults by name (raw
    values, range-checked), e.g. {"PWM_DEADZONE": 41}.
    """

    __slots__ = (
        "_comp_ctrl",
        "_compliance",
        "_deadband_mm",
        "_deadzone",
        "_dither_residual",
        "_force_ctrl",
        "_force_dither",
        "_force_limit_n",
        "_force_setpoint_n",
        "_generator",
        "_have_sample",
        "_ideal",
        "_knee_command",
        "_knee_pwm",
        "_last_counts",
        "_pending_entry",
        "_pos_ctrl",
        "_position_setpoint_mm",
        "_position_u_limit",
        "_pwm_limit",
        "_pwm_open_loop",
        "_sat_high",
        "_sat_low",
        "_soft_max",
        "_soft_max_mm",
        "_soft_min",
        "_soft_min_mm",
        "_stall",
        "_stalled",
        "_u_limit",
        "_watchdog",
        "address",
        "duty",
        "faults",
        "force_count",
        "force_n",
        "mode",
        "position_counts",
        "position_mm",
        "pwm_applied",
        "regs",
        "setpoint_report",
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
    ) -> None:
        self.address = address
        self._ideal = ideal_io
        self.regs = RegisterFile(_KIND, registers)
        period, high = self.regs.raw(R_SQUARE_PERIOD), self.regs.raw(R_SQUARE_HIGH_TICKS)
        if not square_valid(period, high):
            raise ValueError(
                f"registers: SQUARE_HIGH_TICKS {high} must be < SQUARE_PERIOD {period} (0 = half)"
            )
        self.regs.set_identity(BOARD_ID_BASE + address if board_id is None else board_id, BOARD_CAPABILITIES)
        self.mode = IDLE
        self.regs.set_raw(R_MODE, IDLE)
        self.faults = 0
        self.status = 0
        self.tick_count = 0
        self.position_counts = 0
        self.position_mm = 0.0
        self.force_count = 0
        self.force_n = 0.0
        self.duty: float = 0
        self.pwm_applied = 0
        self.setpoint_report = 0
        self._have_sample = False
        self._dither_residual = 0.0
        self._last_counts = 0
        self._pending_entry = False
        self._sat_high = self._sat_low = False
        self._stalled = False
        self._generator: PrbsGenerator | SquareGenerator | None = None
        self._watchdog = Watchdog(0)
        self._stall = StallDetector()
        law = ControlLaw(self.regs.raw(R_CONTROL_LAW))
        self._pos_ctrl = PfcController(decode_bank(self.regs, "POSITION"), law)
        self._force_ctrl = PfcController(decode_bank(self.regs, "FORCE"), law)
        self._comp_ctrl = PfcController(decode_bank(self.regs, "COMPLIANCE"), law)
        self._compliance = ComplianceLaw(0.0, 0.0, TICK_PERIOD_S, 0.0, 0.0)
        self._decode_settings()

    # -- configuration decoded at write time -----------------------------------------------------------------
    def _decode_settings(self) -> None:
        """Derive the floats the tick uses from the raw registers (on each accepted write, never per tick)."""
        regs = self.regs
        self._pwm_limit = regs.raw(R_PWM_LIMIT)
        self._deadzone = regs.raw(R_PWM_DEADZONE)
        self._u_limit = command_limit(self._pwm_limit, self._deadzone, quantised=not self._ideal)
        self._knee_command = regs.raw(R_KNEE_COMMAND)
        self._knee_pwm = regs.raw(R_KNEE_PWM)
        self._position_u_limit = knee_command_limit(
            self._pwm_limit, self._deadzone, self._knee_command, self._knee_pwm, quantised=not self._ideal
        )
        self._deadband_mm = regs.engineering(R_POSITION_DEADBAND)
        self._force_dither = regs.raw(R_FORCE_DITHER) != 0
        self._pwm_open_loop = regs.raw(R_PWM_OPEN_LOOP)
        self._soft_min = regs.raw(R_SOFT_MIN)
        self._soft_max = regs.raw(R_SOFT_MAX)
        self._soft_min_mm = regs.engineering(R_SOFT_MIN)
        self._soft_max_mm = regs.engineering(R_SOFT_MAX)
        self._position_setpoint_mm = regs.engineering(R_POSITION_SETPOINT)
        self._force_setpoint_n = regs.engineering(R_FORCE_SETPOINT)
        self._force_limit_n = regs.engineering(R_FORCE_LIMIT)
        self._compliance.configure(
            regs.engineering(R_KS),
            regs.engineering(R_KI),
            TICK_PERIOD_S,
            regs.engineering(R_I_LIMIT),
            self._force_limit_n if self._force_limit_n > 0.0 else _FORCE_REFERENCE_MAX_N,
        )
        self._watchdog.timeout_ticks = watchdog_ticks(regs.raw(R_WATCHDOG_MS))

    def _decode_banks(self, touched: set[str]) -> None:
        law = ControlLaw(self.regs.raw(R_CONTROL_LAW))
        controllers = (self._pos_ctrl, self._force_ctrl, self._comp_ctrl)
        for prefix, ctrl in zip(_BANK_PREFIXES, controllers, strict=True):
            if prefix in touched or ctrl.law is not law:
                ctrl.configure(decode_bank(self.regs, prefix), law)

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
        touched_banks: set[str] = set()
        stored = []
        for address, raw in pairs:
            if address == R_MODE:
                mode_request = raw
            elif address == R_CLEAR_FAULTS:
                self.faults &= ~raw
            else:
                stored.append((address, raw))
                bank = _BANK_OF.get(address)
                if bank is not None:
                    touched_banks.add(bank)
        self.regs.apply(stored)
        self._decode_settings()
        if touched_banks or any(address == R_CONTROL_LAW for address, _ in stored):
            self._decode_banks(touched_banks)
        if any(address == R_WATCHDOG_MS for address, _ in stored):
            self._watchdog.configure(self.regs.raw(R_WATCHDOG_MS))
        if mode_request is not None and mode_request != self.mode:
            self._request_mode(mode_request)
        return None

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

    # -- modes -----------------------------------------------------------------------------------------------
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
        self._generator = None
        self._sat_high = self._sat_low = False

    def _trip(self, fault: int) -> None:
        self.faults |= fault
        self._go_idle()

    def _enter_mode(self) -> None:
        """Initialise the new mode's state bumplessly on the current sample (step 3 of the tick)."""
        self._pending_entry = False
        mode = self.mode
        if mode == POSITION:
            u_prev = knee_unmap(
                float(self.duty), float(self._deadzone), float(self._knee_command), float(self._knee_pwm)
            )
        else:
            u_prev = deadzone_unmap(float(self.duty), float(self._deadzone))
        self._sat_high = self._sat_low = False
        self._dither_residual = 0.0
        if mode == POSITION:
            self._pos_ctrl.reset(self.position_mm, u_prev)
        elif mode == FORCE:
            self._force_ctrl.reset(self.force_n, u_prev)
        elif mode == COMPLIANCE:
            self._comp_ctrl.reset(self.force_n, u_prev)
            self._compliance.reset(self._compliance_target_mm() - self.position_mm, self.force_n)
        elif mode == EXCITATION:
            regs = self.regs
            if regs.raw(R_EXC_KIND) == ExcitationKind.PRBS:
                self._generator = PrbsGenerator(
                    regs.raw(R_PRBS_SEED),
                    regs.raw(R_PRBS_BITS),
                    regs.raw(R_PRBS_HOLD),
                    regs.raw(R_PRBS_AMPLITUDE),
                    regs.raw(R_PRBS_OFFSET),
                )
            else:
                self._generator = SquareGenerator(
                    regs.raw(R_SQUARE_PERIOD),
                    regs.raw(R_SQUARE_AMPLITUDE),
                    regs.raw(R_SQUARE_OFFSET),
                    regs.raw(R_SQUARE_HIGH_TICKS),
                )

    def _compliance_target_mm(self) -> float:
        target = self._position_setpoint_mm
        if target < self._soft_min_mm:
            return self._soft_min_mm
        if target > self._soft_max_mm:
            return self._soft_max_mm
        return target

    def observe(self, plant: Plant) -> None:
        """Read the sensors into the live registers without running the control law or the valves (the bridge
        calls it once at power-up, so POSITION and FORCE_ADC are real before the first tick)."""
        self.position_counts = plant.position_counts
        self.force_count = plant.force_count
        self.position_mm = plant.position_mm if self._ideal else self.position_counts * POSITION_COUNT_MM
        self.force_n = (
            plant.force_n if self._ideal else FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * self.force_count
        )
        self._last_counts = self.position_counts
        self._have_sample = True

    # -- the control tick ------------------------------------------------------------------------------------
    def tick(self, plant: Plant) -> None:
        """Run one sample Ts: sensors, safety, the mode's law, valves (``plant.step``), status."""
        counts = plant.position_counts
        adc = plant.force_count
        if self._ideal:
            position_mm = plant.position_mm
            force_n = plant.force_n
        else:
            position_mm = counts * POSITION_COUNT_MM
            force_n = FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * adc  # eq (40)
        self.position_counts = counts
        self.position_mm = position_mm
        self.force_count = adc
        self.force_n = force_n

        sensor_bad = self._have_sample and sensor_fault(counts, self._last_counts, adc)
        if sensor_bad:
            self.faults |= _F_SENSOR
        mode = self.mode
        if mode != IDLE:
            trip = 0
            if self._watchdog.tick(True):
                trip |= _F_WATCHDOG
            if force_limit_exceeded(force_n, self._force_limit_n):
                trip |= _F_FORCE_LIMIT
            if sensor_bad:
                trip |= _F_SENSOR
            if trip:
                self._trip(trip)
                mode = IDLE
            elif self._pending_entry:
                self._enter_mode()
        else:
            self._watchdog.tick(False)

        saturated = False
        duty: float = 0
        setpoint_report = 0
        if mode in _CLOSED_LOOP:
            if mode == POSITION:
                ctrl = self._pos_ctrl
                reference = self._position_setpoint_mm
                if reference < self._soft_min_mm:
                    reference = self._soft_min_mm
                elif reference > self._soft_max_mm:
                    reference = self._soft_max_mm
                measured = position_mm
                setpoint_report = round_pwm(reference / POSITION_COUNT_MM)
            else:
                measured = force_n
                if mode == FORCE:
                    ctrl = self._force_ctrl
                    reference = self._force_setpoint_n
                else:
                    ctrl = self._comp_ctrl
                    reference = self._compliance.reference(
                        self._compliance_target_mm() - position_mm, self._sat_high, self._sat_low
                    )
                setpoint_report = round_pwm(reference / _FORCE_UNIT_N)
            command = ctrl.output(reference, measured)
            if mode == POSITION:
                limit = self._position_u_limit
                if in_deadband(reference - measured, self._deadband_mm):
                    command = 0.0
            else:
                limit = self._u_limit
            self._sat_high = command >= limit
            self._sat_low = command <= -limit
            saturated = self._sat_high or self._sat_low
            command = clamp(command, limit)
            if self._ideal:
                pass
            elif mode != POSITION and self._force_dither:
                applied = dither_round(command, self._dither_residual, limit)
                self._dither_residual += command - applied
                command = applied
            else:
                command = round_pwm(command)
            ctrl.update(command, measured)
            if mode == POSITION:
                duty = knee_map(command, self._deadzone, self._knee_command, self._knee_pwm)
            else:
                duty = deadzone_map(command, self._deadzone)
            if not self._ideal:
                duty = round_pwm(duty)
        elif mode in _RAW_DUTY:
            raw = self._pwm_open_loop if mode == OPEN_LOOP else self._generator.next_pwm()  # type: ignore[union-attr]
            limit_pwm = self._pwm_limit
            saturated = raw > limit_pwm or raw < -limit_pwm
            duty = limit_pwm if raw > limit_pwm else -limit_pwm if raw < -limit_pwm else raw
            setpoint_report = duty

        at_soft_limit = counts < self._soft_min or counts > self._soft_max
        if (
            mode != IDLE
            and at_soft_limit
            and soft_limit_violated(counts, duty, self._soft_min, self._soft_max)
        ):
            self._trip(_F_SOFT_LIMIT)
            mode = IDLE
            duty = 0
            saturated = False
            setpoint_report = 0

        plant.step(duty)

        self.duty = duty
        pwm = duty if not self._ideal else round_pwm(duty)
        self.pwm_applied = pwm
        self.setpoint_report = setpoint_report
        self._last_counts = counts
        self._have_sample = True
        self._stalled = self._stall.update(counts, duty, self._deadzone)
        status = 0
        if mode != IDLE:
            status |= _S_RUNNING
            if self._watchdog.timeout_ticks:
                status |= _S_WATCHDOG_ARMED
        if saturated:
            status |= _S_PWM_SATURATED
        if at_soft_limit:
            status |= _S_AT_SOFT_LIMIT
        if self._stalled:
            status |= _S_STALLED
        if self.faults:
            status |= _S_FAULT_ACTIVE
        if mode == COMPLIANCE and self._compliance.held:
            status |= _S_INTEGRATOR_CLAMPED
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
