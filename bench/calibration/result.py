"""What a valve calibration measured and the compensation registers it derives (one frozen record)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from bench.calibration.deadzone import DeadZone
from bench.calibration.knee import Knee
from bench.calibration.model import VelocityModel
from bench.calibration.speed import SpeedCurve

MEASURED_REGISTERS: tuple[str, ...] = ("PWM_DEADZONE", "POSITION_KNEE_COMMAND", "POSITION_KNEE_PWM")
"""The registers a calibration sets (protocol/register_map.py). POSITION_KNEE_COMMAND is the rule's chosen
u_k, written with the measured p_k because the two only mean something together."""

DESIGN_REGISTERS: tuple[str, ...] = ("POSITION_DEADBAND", "FORCE_PWM_DITHER")
"""Valve-handling registers that are design choices, not measurements: the position deadband trades a
steady-state error of at most the band for no hunting, the force-loop dither removes a rounding bias. A
calibration reads them (they are in its record) and leaves them as the user or the campaign set them."""


@dataclass(frozen=True)
class DeadZones:
    """Both directions' dead zones. ``used_pwm`` is the larger dead zone (the largest duty that leaves a
    valve closed); ``threshold_pwm`` the larger opening threshold (the smallest duty that opens either
    valve), which PWM_DEADZONE gets, so that every nonzero command opens the valve of either direction (the
    firmware has one PWM_DEADZONE for both, and maps every command |u| > 0 to at least it)."""

    extend: DeadZone
    retract: DeadZone

    @property
    def used_pwm(self) -> int:
        return max(self.extend.deadzone_pwm, self.retract.deadzone_pwm)

    @property
    def threshold_pwm(self) -> int:
        return max(self.extend.first_open_pwm, self.retract.first_open_pwm)


@dataclass(frozen=True)
class ValveCalibration:
    """A valve calibration of one board: the dead zones, the speed characteristic, the knee and the model it
    was matched to, the geometry it ran in (soft limits; the extending and the retracting stroke's measuring
    windows, mm; the lowest and highest position the rod reached), the device time it took,
    and the board's valve-handling registers before it (:data:`MEASURED_REGISTERS` and
    :data:`DESIGN_REGISTERS`, engineering units)."""

    board: int
    deadzone: DeadZones
    speed: SpeedCurve
    knee: Knee
    model: VelocityModel
    soft_limits_mm: tuple[float, float]
    windows_mm: tuple[tuple[float, float], tuple[float, float]]
    device_s: float
    travel_mm: tuple[float, float]
    registers_before: Mapping[str, float] = field(default_factory=dict)

    def registers(self) -> dict[str, float]:
        """The compensation registers to write, by name, in engineering units (protocol/register_map.py)."""
        return {
            "PWM_DEADZONE": self.deadzone.threshold_pwm,
            "POSITION_KNEE_COMMAND": self.knee.command_pwm,
            "POSITION_KNEE_PWM": self.knee.pwm,
        }

    def left_unchanged(self) -> dict[str, float]:
        """The design-choice registers as the board had them (:data:`DESIGN_REGISTERS`)."""
        return {k: self.registers_before[k] for k in DESIGN_REGISTERS if k in self.registers_before}
