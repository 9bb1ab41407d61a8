"""The six control modes, one object each: what the valves get in that mode, tick by tick.

Every mode has the same four methods, so the board's tick calls whichever runs without knowing which:

* ``enter(sensors, duty)``: the mode starts on this tick's sample (:class:`Sensors`), bumplessly: its
  controller is initialised so that the first duty continues ``duty``, the one the valves had (the closed-
  loop modes map it back to the command that produces it through their valve map);
* ``duty(sensors)``: this tick's signed duty, with what telemetry and STATUS report of it left
  in ``setpoint`` (the sample's setpoint field), ``saturated`` (PWM_SATURATED) and ``status`` (further
  STATUS bits);
* ``configure()``: reload what the mode caches from the board's :class:`BoardSettings` (gain banks and
  laws), after every accepted write;
* ``reset()``: the power-up state.

The board builds one of each at power-up; nothing is built per tick or per mode change (the generators are
re-armed, not replaced). Values that come from registers are read from the settings as the tick needs them.

Closed-loop modes (position, force, compliance): the PFC-O command is clamped to the command limit, rounded
to a whole PWM count (or, in the force loop with FORCE_PWM_DITHER, rounded with error feedback), fed to the
controller's model (the saturated command, before the valve map, so the model never winds up), then mapped
through the valve map and rounded again: that duty is what the valves get. All of it in the firmware's exact
integer arithmetic (:mod:`emulator.firmware.fixed`, :mod:`emulator.firmware.pfc_fixed`), the same bits as
the C99 core computes; only the ``ideal_io`` verification board runs the laws in floats, unrounded.
Position mode's map is the valve characteristic inverse through the knee, and its command is 0 inside
POSITION_DEADBAND; the force loop maps through the plain dead-zone compensation
(:mod:`emulator.firmware.actuation`). Open loop and excitation send
their duty raw, clamped to +-PWM_LIMIT only, so that identification sees the raw valve.
"""

from __future__ import annotations

from typing import ClassVar

from emulator.firmware.actuation import (
    clamp,
    deadzone_map,
    deadzone_map_counts,
    deadzone_unmap,
    in_deadband,
    knee_map,
    knee_map_counts,
    knee_unmap,
    unmap_denominator,
    unmap_numerator,
)
from emulator.firmware.compliance import N7_PER_N, ComplianceLaw
from emulator.firmware.excitation import PrbsGenerator, SquareGenerator
from emulator.firmware.fixed import q_add, q_int, q_ratio, q_round, q_sub
from emulator.firmware.pfc import PfcController, PfcGains
from emulator.firmware.pfc_fixed import FixedPfcController
from emulator.firmware.settings import BoardSettings
from protocol.constants import ControlLaw, ExcitationKind, Mode, StatusBit
from protocol.firmware import (
    E4_PER_FORCE_UNIT,
    N7_PER_FORCE_E4,
    N7_PER_FORCE_UNIT,
    force_e4,
    round_half_away,
)

COUNT_DECIMALS = 2
"""An encoder count is 10^-2 mm (POSITION_COUNT_MM)."""
FORCE_E4_DECIMALS = 4
"""The force loop measures in 10^-4 N (eq 40 exactly: protocol.firmware.force_e4)."""

_S_INTEGRATOR_CLAMPED = int(StatusBit.INTEGRATOR_CLAMPED)


class Sensors:
    """One tick's sample, as the board read it: the raw counts, and the values the laws run on.

    ``counts`` (encoder, 0.01 mm) and ``adc`` (force ADC n_p) are what the hardware gives; ``position_mm``
    and ``force_n`` are them in mm and N (the plant's true values in the ``ideal_io`` configuration). The
    PFC-O loops run on the engineering values; the compliance law, the deadband and the safety checks on
    the counts, exactly. The board owns one and refills it every tick.
    """

    __slots__ = ("adc", "counts", "force_n", "position_mm")

    def __init__(self) -> None:
        self.counts = self.adc = 0
        self.position_mm = self.force_n = 0.0

    def clear(self) -> None:
        """The power-up state: nothing read."""
        self.counts = self.adc = 0
        self.position_mm = self.force_n = 0.0


class ControlMode:
    """The interface every mode has; as it stands, the idle mode's behaviour: valves closed, nothing held."""

    __slots__ = ("_settings", "saturated", "setpoint", "status")
    mode: ClassVar[Mode]

    def __init__(self, settings: BoardSettings) -> None:
        self._settings = settings
        self.saturated = False
        self.setpoint = 0
        self.status = 0

    def configure(self) -> None:
        """Reload what the mode caches from the settings (after every accepted write)."""

    def reset(self) -> None:
        """The power-up state."""
        self.saturated = False
        self.setpoint = 0
        self.status = 0

    def enter(self, sensors: Sensors, duty: float) -> None:
        """Start on this tick's sample, continuing ``duty`` (the valves' duty of the last tick)."""

    def duty(self, sensors: Sensors) -> float:
        """This tick's signed duty (setpoint, saturated and status describe it afterwards)."""
        return 0


class IdleMode(ControlMode):
    """Valves closed. Entered at once (not at the next tick) by a MODE write, a trip or a safe shutdown."""

    __slots__ = ()
    mode = Mode.IDLE


class _RawDutyMode(ControlMode):
    """A duty for the valves as it is, clamped to +-PWM_LIMIT only; the sample's setpoint is that duty."""

    __slots__ = ()

    def _clamped(self, raw: int) -> int:
        limit = self._settings.pwm_limit
        self.saturated = raw > limit or raw < -limit
        duty = limit if raw > limit else -limit if raw < -limit else raw
        self.setpoint = duty
        return duty


class OpenLoopMode(_RawDutyMode):
    """PWM_OPEN_LOOP to the valves."""

    __slots__ = ()
    mode = Mode.OPEN_LOOP

    def duty(self, sensors: Sensors) -> float:
        return self._clamped(self._settings.pwm_open_loop)


class ExcitationMode(_RawDutyMode):
    """The board's identification signal (EXC_KIND: PRBS or square wave), from phase 0 at the entry tick,
    so an identification experiment's input timing is exact (:mod:`emulator.firmware.excitation`)."""

    __slots__ = ("_generator", "_prbs", "_square")
    mode = Mode.EXCITATION

    def __init__(self, settings: BoardSettings) -> None:
        super().__init__(settings)
        self._prbs = PrbsGenerator.silent()
        self._square = SquareGenerator.silent()
        self._generator: PrbsGenerator | SquareGenerator = self._prbs

    def reset(self) -> None:
        super().reset()
        self._prbs.stop()
        self._square.stop()
        self._generator = self._prbs

    def enter(self, sensors: Sensors, duty: float) -> None:
        s = self._settings
        if s.excitation_kind == ExcitationKind.PRBS:
            self._prbs.start(
                s.prbs_seed, s.prbs_bits, s.prbs_hold_ticks, s.prbs_amplitude_pwm, s.prbs_offset_pwm
            )
            self._generator = self._prbs
        else:
            self._square.start(
                s.square_period_ticks, s.square_amplitude_pwm, s.square_offset_pwm, s.square_high_ticks
            )
            self._generator = self._square

    def duty(self, sensors: Sensors) -> float:
        return self._clamped(self._generator.next_pwm())


class _ClosedLoopMode(ControlMode):
    """What the three closed-loop modes share: a PFC-O controller on one gain bank, and the command's way
    from the law to the model (clamp, whole counts, model update).

    The board's own path is exact integer arithmetic (:mod:`emulator.firmware.fixed`): the controller
    :class:`FixedPfcController`, the measurement in counts (position) or 1e-4 N (force), the command in
    Q32 until it is clamped and rounded (:meth:`_apply`), the valve maps in whole counts. The ``ideal_io``
    verification board runs the same laws in floats (:class:`PfcController`, :meth:`_apply_ideal`), with
    nothing rounded, so that it is the linear design exactly."""

    __slots__ = ("_high", "_low", "_residual", "controller", "fixed")
    unit_decimals: ClassVar[int]
    """The measurement's unit as 10^-unit_decimals of the model's output unit (counts of 0.01 mm, 1e-4 N)."""

    def __init__(self, settings: BoardSettings) -> None:
        super().__init__(settings)
        self.controller = PfcController(self._gains(), settings.control_law)
        self.fixed = FixedPfcController()
        self._high = self._low = False
        self._residual = 0

    def _gains(self) -> PfcGains:
        raise NotImplementedError

    def _bank_raw(self) -> tuple[int, ...]:
        raise NotImplementedError

    def configure(self) -> None:
        s = self._settings
        if s.quantised:
            offset_free = s.control_law is ControlLaw.OFFSET_FREE
            self.fixed.configure(self._bank_raw(), offset_free, self.unit_decimals)
        else:
            self.controller.configure(self._gains(), s.control_law)

    def reset(self) -> None:
        super().reset()
        self.controller.clear()
        self.fixed.clear()
        self._high = self._low = False
        self._residual = 0

    def _start(self, measured: int, duty: int, knee_command: int, knee_pwm: int) -> None:
        """Bumpless start at the measurement (in its integer unit) after ``duty``: the command that the
        valve map (dead zone, and the knee u_k, p_k; u_k = 0: none) turns into it, exactly."""
        dz = self._settings.deadzone_pwm
        self.fixed.reset(
            measured,
            10**self.unit_decimals,
            unmap_numerator(duty, dz, knee_command, knee_pwm),
            unmap_denominator(duty, dz, knee_command, knee_pwm),
        )
        self._high = self._low = False
        self._residual = 0

    def _start_ideal(self, measured: float, u_prev: float) -> None:
        self.controller.reset(measured, u_prev)
        self._high = self._low = False
        self._residual = 0

    def _apply(self, command: int, measured: int, limit: int, dither: bool) -> int:
        """The law's command (q) clamped to +-``limit`` whole counts and rounded (halves away from zero;
        with ``dither`` the residual carried from the last tick is added first and the new one kept, exactly
        in q), fed to the model; returns the whole-count command applied. ``_high`` / ``_low`` tell whether
        it was at the limit (the compliance anti-windup reads them at the next tick)."""
        bound = q_int(limit)
        high = command >= bound
        low = command <= -bound
        self._high = high
        self._low = low
        self.saturated = high or low
        clamped = bound if high else -bound if low else command
        if dither:
            applied = q_round(q_add(clamped, self._residual))
            applied = limit if applied > limit else -limit if applied < -limit else applied
            self._residual = q_add(self._residual, q_sub(clamped, q_int(applied)))
        else:
            applied = q_round(clamped)
        self.fixed.update(q_int(applied), measured)
        return applied

    def _apply_ideal(self, command: float, measured: float, limit: float) -> float:
        """The verification board's command: clamped to +-``limit``, not rounded, fed to the model."""
        high = command >= limit
        low = command <= -limit
        self._high = high
        self._low = low
        self.saturated = high or low
        command = clamp(command, limit)
        self.controller.update(command, measured)
        return command


class PositionMode(_ClosedLoopMode):
    """Position PFC-O (POSITION bank) on POSITION_SETPOINT clamped to the soft limits; the setpoint reported
    is that target in counts."""

    __slots__ = ()
    mode = Mode.POSITION
    unit_decimals = COUNT_DECIMALS

    def _gains(self) -> PfcGains:
        return self._settings.position_gains

    def _bank_raw(self) -> tuple[int, ...]:
        return self._settings.position_bank_raw

    def enter(self, sensors: Sensors, duty: float) -> None:
        s = self._settings
        if not s.quantised:
            u_prev = knee_unmap(float(duty), float(s.deadzone_pwm), float(s.knee_command), float(s.knee_pwm))
            self._start_ideal(sensors.position_mm, u_prev)
            return
        self._start(sensors.counts, int(duty), s.knee_command, s.knee_pwm)

    def duty(self, sensors: Sensors) -> float:
        s = self._settings
        target = s.position_target_counts
        self.setpoint = target
        if not s.quantised:
            command = self.controller.output(s.position_target_mm, sensors.position_mm)
            if in_deadband(target - sensors.counts, s.position_deadband_counts):
                command = 0.0
            command = self._apply_ideal(command, sensors.position_mm, s.position_command_limit)
            return knee_map(command, s.deadzone_pwm, s.knee_command, s.knee_pwm)
        measured = q_int(sensors.counts)
        q_command = self.fixed.output(q_int(target), measured)
        if in_deadband(target - sensors.counts, s.position_deadband_counts):
            q_command = 0
        applied = self._apply(q_command, measured, s.position_command_limit_counts, False)
        return knee_map_counts(applied, s.deadzone_pwm, s.knee_command, s.knee_pwm)


class _ForceLoopMode(_ClosedLoopMode):
    """The force loop (force and compliance modes): dead-zone compensated, optionally dithered; the
    setpoint reported is the force reference in the force registers' unit."""

    __slots__ = ()
    unit_decimals = FORCE_E4_DECIMALS

    def enter(self, sensors: Sensors, duty: float) -> None:
        s = self._settings
        if not s.quantised:
            self._start_ideal(sensors.force_n, deadzone_unmap(float(duty), float(s.deadzone_pwm)))
            return
        self._start(force_e4(sensors.adc), int(duty), 0, 0)

    def _force_duty(self, reference_q: int, reference_n: float, setpoint: int, sensors: Sensors) -> float:
        """The duty for the force reference (``reference_q``: q of 1e-4 N; ``reference_n`` the same in N
        for the verification board), reporting ``setpoint`` (0.01 N) in telemetry."""
        s = self._settings
        self.setpoint = setpoint
        if not s.quantised:
            command = self.controller.output(reference_n, sensors.force_n)
            command = self._apply_ideal(command, sensors.force_n, s.command_limit)
            return deadzone_map(command, s.deadzone_pwm)
        measured = q_int(force_e4(sensors.adc))
        q_command = self.fixed.output(reference_q, measured)
        applied = self._apply(q_command, measured, s.command_limit_counts, s.force_dither)
        return deadzone_map_counts(applied, s.deadzone_pwm)


class ForceMode(_ForceLoopMode):
    """Force PFC-O (FORCE bank) on FORCE_SETPOINT."""

    __slots__ = ()
    mode = Mode.FORCE

    def _gains(self) -> PfcGains:
        return self._settings.force_gains

    def _bank_raw(self) -> tuple[int, ...]:
        return self._settings.force_bank_raw

    def duty(self, sensors: Sensors) -> float:
        s = self._settings
        raw = s.force_setpoint_raw
        return self._force_duty(q_int(raw * E4_PER_FORCE_UNIT), s.force_setpoint_n, raw, sensors)


class ComplianceMode(_ForceLoopMode):
    """Compliance: eq (41)-(42) on the position target (:mod:`emulator.firmware.compliance`) gives the force
    reference r_F of the inner force PFC-O (COMPLIANCE bank). Entered so that r_F equals the measured force;
    STATUS shows INTEGRATOR_CLAMPED while the anti-windup holds the integrator."""

    __slots__ = ("law",)
    mode = Mode.COMPLIANCE

    def __init__(self, settings: BoardSettings) -> None:
        self.law = ComplianceLaw(0, 0, 0, 0)
        super().__init__(settings)

    def _gains(self) -> PfcGains:
        return self._settings.compliance_gains

    def _bank_raw(self) -> tuple[int, ...]:
        return self._settings.compliance_bank_raw

    def configure(self) -> None:
        super().configure()
        s = self._settings
        self.law.configure(s.ks_raw, s.ki_raw, s.compliance_i_limit_raw, s.compliance_force_limit_raw)

    def reset(self) -> None:
        super().reset()
        self.law.clear()

    def enter(self, sensors: Sensors, duty: float) -> None:
        super().enter(sensors, duty)
        self.law.reset(self._settings.position_target_counts - sensors.counts, sensors.adc)

    def duty(self, sensors: Sensors) -> float:
        law = self.law
        error = self._settings.position_target_counts - sensors.counts
        reference = law.reference(error, self._high, self._low)  # exact, in 1e-7 N
        setpoint = round_half_away(reference, N7_PER_FORCE_UNIT)
        reference_q = q_ratio(reference, N7_PER_FORCE_E4)
        duty = self._force_duty(reference_q, reference / N7_PER_N, setpoint, sensors)
        self.status = _S_INTEGRATOR_CLAMPED if law.held else 0
        return duty


MODE_TYPES: tuple[type[ControlMode], ...] = (
    IdleMode,
    OpenLoopMode,
    PositionMode,
    ForceMode,
    ComplianceMode,
    ExcitationMode,
)
"""One class per MODE value, indexed by it."""
if [t.mode for t in MODE_TYPES] != list(Mode):
    raise ImportError("MODE_TYPES must list one mode class per protocol Mode, in the order of their values")
