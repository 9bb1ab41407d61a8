"""The calibration file: a :class:`ValveCalibration` as a JSON-ready mapping and as TOML text, and the
registers read back out of such a mapping (for a campaign or ``pneumo-bench set`` to apply).

The mapping is strict JSON (no NaN: a value that was not measured is left out of TOML and null in JSON).
Its ``registers`` table holds exactly what the calibration writes, in engineering units; the rest is the
measurement behind it::

    format = "pneumo-hil/valve-calibration"    format_version = 1
    board, created_utc, package_version, device_s, written
    soft_limits_mm, travel_mm, extend_window_mm, retract_window_mm
    [registers]        PWM_DEADZONE, POSITION_KNEE_COMMAND, POSITION_KNEE_PWM
    [left_unchanged]   POSITION_DEADBAND, FORCE_PWM_DITHER as the board had them (design choices)
    [registers_before] the valve-handling registers before the calibration
    [deadzone]         used_pwm, threshold_pwm; extend / retract: deadzone_pwm, first_open_pwm,
                       contradicting, probes
    [speed]            skipped_pwm; points: duty_pwm, extend_mm_s, retract_mm_s, mean_mm_s (or *_missed)
    [knee]             command_pwm, pwm, target_speed_mm_s, duty_pwm_exact, bracket_pwm, reached
    [model]            source, a, b, ts_s, integrator_pole, speed_gain_mm_s_per_pwm
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

from bench.calibration.deadzone import DeadZone
from bench.calibration.errors import CalibrationFileError
from bench.calibration.result import MEASURED_REGISTERS, ValveCalibration
from bench.calibration.speed import Stroke, StrokeSpeed
from protocol.errors import RegisterError
from protocol.registers import by_name
from protocol.values import to_raw

FORMAT = "pneumo-hil/valve-calibration"
FORMAT_VERSION = 1


def _finite(value: float | None, digits: int = 4) -> float | None:
    """A measured value rounded to ``digits`` decimals (the record's precision; sensors resolve 0.01 mm
    and 0.84 N), None when it is missing or not finite (strict JSON, and TOML has no NaN)."""
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits) + 0.0  # + 0.0: no -0.0 in the file


def _exact(value: float) -> float:
    """A model coefficient as written in its source (the register table's fixed point turns 1.09 into
    1.0899999999999999): ten significant digits."""
    return float(f"{value:.10g}")


def _deadzone(dz: DeadZone) -> dict[str, Any]:
    return {
        "deadzone_pwm": dz.deadzone_pwm,
        "first_open_pwm": dz.first_open_pwm,
        "contradicting": dz.contradicting,
        "probes": [
            {
                "duty_pwm": p.duty_pwm,
                "opened": p.opened,
                "force_change_n": _finite(p.force_change_n, 3),
                "motion_mm": _finite(p.motion_mm),
                "held_s": _finite(p.held_s, 2),
            }
            for p in dz.probes
        ],
    }


def _stroke(prefix: str, stroke: Stroke) -> dict[str, Any]:
    if isinstance(stroke, StrokeSpeed):
        return {
            f"{prefix}_mm_s": _finite(stroke.speed_mm_s, 2),
            f"{prefix}_halves_mm_s": [_finite(v, 2) for v in stroke.half_speeds_mm_s],
            f"{prefix}_samples": stroke.samples,
            f"{prefix}_residual_mm": _finite(stroke.residual_mm),
        }
    return {f"{prefix}_mm_s": None, f"{prefix}_missed": stroke.reason}


def calibration_document(
    cal: ValveCalibration, *, created_utc: str | None = None, package_version: str | None = None
) -> dict[str, Any]:
    """The calibration file's mapping (module doc), strict-JSON ready."""
    body: dict[str, Any] = {"format": FORMAT, "format_version": FORMAT_VERSION, "board": f"0x{cal.board:02X}"}
    if created_utc is not None:
        body["created_utc"] = created_utc
    if package_version is not None:
        body["package_version"] = package_version
    body.update(
        device_s=_finite(cal.device_s, 2),
        soft_limits_mm=list(cal.soft_limits_mm),
        travel_mm=[_finite(v) for v in cal.travel_mm],
        extend_window_mm=list(cal.windows_mm[0]),
        retract_window_mm=list(cal.windows_mm[1]),
        registers=cal.registers(),
        left_unchanged=cal.left_unchanged(),
        registers_before=dict(cal.registers_before),
        deadzone={
            "used_pwm": cal.deadzone.used_pwm,
            "threshold_pwm": cal.deadzone.threshold_pwm,
            "extend": _deadzone(cal.deadzone.extend),
            "retract": _deadzone(cal.deadzone.retract),
        },
        speed={
            "skipped_pwm": list(cal.speed.skipped_pwm),
            "points": [
                {
                    "duty_pwm": p.duty_pwm,
                    "mean_mm_s": _finite(p.mean_mm_s, 2),
                    **_stroke("extend", p.extend),
                    **_stroke("retract", p.retract),
                }
                for p in cal.speed.points
            ],
        },
        knee={
            "command_pwm": cal.knee.command_pwm,
            "pwm": cal.knee.pwm,
            "target_speed_mm_s": _finite(cal.knee.target_speed_mm_s, 3),
            "duty_pwm_exact": _finite(cal.knee.duty_pwm_exact, 2),
            "bracket_pwm": None if cal.knee.bracket_pwm is None else list(cal.knee.bracket_pwm),
            "reached": cal.knee.reached,
        },
        model={
            "source": cal.model.source,
            "a": [_exact(v) for v in cal.model.a],
            "b": [_exact(v) for v in cal.model.b],
            "ts_s": cal.model.ts_s,
            "integrator_pole": _finite(cal.model.integrator_pole, 6),
            "speed_gain_mm_s_per_pwm": _finite(cal.model.speed_gain_mm_s_per_pwm, 6),
        },
    )
    return body


def json_text(document: Mapping[str, Any]) -> str:
    """Strict JSON (ValueError on NaN or infinity), pretty-printed."""
    return json.dumps(document, indent=2, allow_nan=False) + "\n"


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"TOML has no place for {value!r} here")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, Mapping):
        items = [f"{_key(k)} = {_toml_value(v)}" for k, v in value.items() if v is not None]
        return "{" + ", ".join(items) + "}"
    if isinstance(value, list | tuple):
        if any(isinstance(v, Mapping) for v in value):
            return "[\n" + "".join(f"  {_toml_value(v)},\n" for v in value) + "]"
        return "[" + ", ".join(_toml_value(v) for v in value if v is not None) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def _toml_table(prefix: str, table: Mapping[str, Any], lines: list[str]) -> None:
    for key, value in table.items():
        if value is not None and not isinstance(value, Mapping):
            lines.append(f"{_key(key)} = {_toml_value(value)}")
    for key, value in table.items():
        if isinstance(value, Mapping):
            name = f"{prefix}.{_key(key)}" if prefix else _key(key)
            lines.extend(("", f"[{name}]"))
            _toml_table(name, value, lines)


def toml_text(document: Mapping[str, Any], comment: str = "") -> str:
    """TOML of a mapping of scalars, lists and tables; None values are left out (TOML has no null), a list
    of tables becomes an array of inline tables. ``comment`` lines go first."""
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    _toml_table("", document, lines)
    return "\n".join(lines) + "\n"


def registers_from_document(document: Mapping[str, Any], where: str) -> dict[str, float]:
    """The ``registers`` of a calibration mapping, checked: the format, exactly the calibrated registers,
    each value within its register's range. CalibrationFileError naming ``where`` and the problem."""
    if document.get("format") != FORMAT:
        raise CalibrationFileError(f"{where}: not a valve calibration (format {document.get('format')!r})")
    if document.get("format_version") != FORMAT_VERSION:
        raise CalibrationFileError(
            f"{where}: format_version {document.get('format_version')!r} is not supported"
        )
    registers = document.get("registers")
    if not isinstance(registers, Mapping) or set(registers) != set(MEASURED_REGISTERS):
        raise CalibrationFileError(f"{where}: 'registers' must hold exactly {', '.join(MEASURED_REGISTERS)}")
    out: dict[str, float] = {}
    for name in MEASURED_REGISTERS:
        value = registers[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CalibrationFileError(f"{where}: registers.{name} must be a number, got {value!r}")
        try:
            to_raw(by_name(name), value)
        except RegisterError as exc:
            raise CalibrationFileError(f"{where}: registers.{name}: {exc}") from None
        out[name] = value
    return out
