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
through the valve map and rounded again: that duty is what the valves get. Position mode's map is the valve
characteristic inverse through the knee, and its command is 0 inside POSITION_DEADBAND; the force loop maps
through the plain dead-zone compensation (:mod:`emulator.firmware.actuation`). Open loop and excitation send
their duty raw, clamped to +-PWM_LIMIT only, so that identification sees the raw valve.
"""

from __future__ import annotations

from typing import ClassVar

from emulator.firmware.actuation import (
    clamp,
    deadzone_map,
    deadzone_unmap,
    dither_round,
    in_deadband,
    knee_map,
    knee_unmap,
    round_pwm,
)
from emulator.firmware.compliance import N7_PER_N, ComplianceLaw
from emulator.firmware.excitation import PrbsGenerator, SquareGenerator
from emulator.firmware.pfc import PfcController, PfcGains
from emulator.firmware.settings import BoardSettings
from protocol.constants import ExcitationKind, Mode, StatusBit
from protocol.firmware import N7_PER_FORCE_UNIT, round_half_away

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
    from the law to the model (clamp, whole counts, model update: :meth:`_apply`)."""

    __slots__ = ("_high", "_low", "_residual", "controller")

    def __init__(self, settings: BoardSettings) -> None:
        super().__init__(settings)
        self.controller = PfcController(self._gains(), settings.control_law)
        self._high = self._low = False
        self._residual = 0.0

    def _gains(self) -> PfcGains:
        raise NotImplementedError

    def configure(self) -> None:
        self.controller.configure(self._gains(), self._settings.control_law)

    def reset(self) -> None:
        super().reset()
        self.controller.clear()
        self._high = self._low = False
        self._residual = 0.0

    def _start(self, measured: float, u_prev: float) -> None:
        self.controller.reset(measured, u_prev)
        self._high = self._low = False
        self._residual = 0.0

    def _apply(self, command: float, measured: float, limit: float, dither: bool) -> float:
        """The law's command clamped to +-``limit``, in whole PWM counts (with error feedback when
        ``dither``), and fed to the model; returns the command applied. ``_high`` / ``_low`` tell whether it
        was at the limit (the compliance anti-windup reads them at the next tick)."""
        high = command >= limit
        low = command <= -limit
        self._high = high
        self._low = low
        self.saturated = high or low
        command = clamp(command, limit)
        if self._settings.quantised:
            if dither:
                applied = dither_round(command, self._residual, limit)
                self._residual += command - applied
                command = applied
            else:
                command = round_pwm(command)
        self.controller.update(command, measured)
        return command


class PositionMode(_ClosedLoopMode):
    """Position PFC-O (POSITION bank) on POSITION_SETPOINT clamped to the soft limits; the setpoint reported
    is that target in counts."""

    __slots__ = ()
    mode = Mode.POSITION

    def _gains(self) -> PfcGains:
        return self._settings.position_gains

    def enter(self, sensors: Sensors, duty: float) -> None:
        s = self._settings
        u_prev = knee_unmap(float(duty), float(s.deadzone_pwm), float(s.knee_command), float(s.knee_pwm))
        self._start(sensors.position_mm, u_prev)

    def duty(self, sensors: Sensors) -> float:
        s = self._settings
        position_mm = sensors.position_mm
        target = s.position_target_counts
        self.setpoint = target
        command = self.controller.output(s.position_target_mm, position_mm)
        if in_deadband(target - sensors.counts, s.position_deadband_counts):
            command = 0.0
        command = self._apply(command, position_mm, s.position_command_limit, False)
        duty = knee_map(command, s.deadzone_pwm, s.knee_command, s.knee_pwm)
        return round_pwm(duty) if s.quantised else duty


class _ForceLoopMode(_ClosedLoopMode):
    """The force loop (force and compliance modes): dead-zone compensated, optionally dithered; the
    setpoint reported is the force reference in the force registers' unit."""

    __slots__ = ()

    def enter(self, sensors: Sensors, duty: float) -> None:
        s = self._settings
        self._start(sensors.force_n, deadzone_unmap(float(duty), float(s.deadzone_pwm)))

    def _force_duty(self, reference: float, setpoint: int, force_n: float) -> float:
        """The duty for the force ``reference`` (N), reporting ``setpoint`` (0.01 N) in telemetry."""
        s = self._settings
        self.setpoint = setpoint
        command = self.controller.output(reference, force_n)
        command = self._apply(command, force_n, s.command_limit, s.force_dither)
        duty = deadzone_map(command, s.deadzone_pwm)
        return round_pwm(duty) if s.quantised else duty


class ForceMode(_ForceLoopMode):
    """Force PFC-O (FORCE bank) on FORCE_SETPOINT."""

    __slots__ = ()
    mode = Mode.FORCE

    def _gains(self) -> PfcGains:
        return self._settings.force_gains

    def duty(self, sensors: Sensors) -> float:
        s = self._settings
        return self._force_duty(s.force_setpoint_n, s.force_setpoint_raw, sensors.force_n)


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
        duty = self._force_duty(reference / N7_PER_N, setpoint, sensors.force_n)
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
