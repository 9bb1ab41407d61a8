"""Valve calibration (pure numerics): the dead zone, the static speed characteristic and the position-mode
knee from records of open-loop probes on a board, as the firmware's valve handling needs them
(emulator/firmware/actuation.py; docs/calibration.md).

Arrays in, frozen dataclasses out. Driving the board, reading and writing files are
:mod:`bench.workflows.calibration`'s.
"""

from __future__ import annotations

from bench.calibration.deadzone import (
    DeadZone,
    DeadZoneSearch,
    ProbeResult,
    deadzone_from_probes,
    probe_result,
)
from bench.calibration.errors import CalibrationError, CalibrationFileError, GeometryError, ModelError
from bench.calibration.geometry import StrokeGeometry, stroke_geometry
from bench.calibration.knee import DEFAULT_KNEE_COMMAND, Knee, knee_from_speed_curve
from bench.calibration.model import VelocityModel, eq6_model, velocity_model
from bench.calibration.rest import RestState, rest_state
from bench.calibration.result import DESIGN_REGISTERS, MEASURED_REGISTERS, DeadZones, ValveCalibration
from bench.calibration.speed import (
    SpeedCurve,
    SpeedPoint,
    StrokeMissed,
    StrokeSpeed,
    default_duties,
    speed_duties,
    steady_speed,
)

__all__ = [
    "DEFAULT_KNEE_COMMAND",
    "DESIGN_REGISTERS",
    "MEASURED_REGISTERS",
    "CalibrationError",
    "CalibrationFileError",
    "DeadZone",
    "DeadZoneSearch",
    "DeadZones",
    "GeometryError",
    "Knee",
    "ModelError",
    "ProbeResult",
    "RestState",
    "SpeedCurve",
    "SpeedPoint",
    "StrokeGeometry",
    "StrokeMissed",
    "StrokeSpeed",
    "ValveCalibration",
    "VelocityModel",
    "deadzone_from_probes",
    "default_duties",
    "eq6_model",
    "knee_from_speed_curve",
    "probe_result",
    "rest_state",
    "speed_duties",
    "steady_speed",
    "stroke_geometry",
    "velocity_model",
]
