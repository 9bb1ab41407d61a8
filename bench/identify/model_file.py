"""Identified models as JSON files: structure, coefficients, Ts, operating point, criteria, source runs.

The file (``model.json``) is one JSON object; the keys every reader may rely on:

    format          "pneumo-hil/arx-model"       format_version  1
    na, nb, nk      ARX structure of eq (1) (MATLAB convention, docs/paper.md)
    a               [a1..a_na]: A(z^-1) = 1 + a1 z^-1 + ... + a_na z^-na
    b               [b1..b_nb]: z^-nk B(z^-1) = b1 z^-nk + ... + b_nb z^-(nk+nb-1)
    ts              sample time, s
    output          "position_mm" | "force_n" | a CSV column name;  output_unit  "mm" | "N" | ""
    input           "pwm" or the CSV column name
    u_offset, y_offset   operating point: the model maps u - u_offset (PWM) to y - y_offset
    fit_pct         eq (5) on validation data, simulation;  one_step_fit_pct  the one-step fit (labelled)
    fpe, loss_v, aic_paper, aic_normalized, n_estimation   estimation criteria (eq 2-4)
    poles, zeros    [[re, im], ...];  stable  all poles inside the unit circle
    sources         where the data came from (run databases, CSV files)
plus ``structures`` (the criteria of every structure tried), ``selected_by``, ``detrend``,
``estimation_fraction``, ``created_utc`` and ``package_version``.

This module turns a :class:`ModelFile` into a JSON-ready dict and validates a decoded one; reading and
writing the file is the workflows' (:mod:`bench.workflows.model_files`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.identify.arx import ArxModel
from bench.identify.errors import DataError

FORMAT = "pneumo-hil/arx-model"
FORMAT_VERSION = 1
REQUIRED_KEYS: tuple[str, ...] = ("na", "nb", "nk", "a", "b", "ts", "fit_pct", "fpe")


@dataclass(frozen=True)
class ModelFile:
    """The content of a model JSON file (see the module docstring for the keys)."""

    na: int
    nb: int
    nk: int
    a: tuple[float, ...]
    b: tuple[float, ...]
    ts: float
    fit_pct: float
    fpe: float
    output: str = "y"
    output_unit: str = ""
    input: str = "pwm"
    u_offset: float = 0.0
    y_offset: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict)
    """Every other key of the file (criteria, poles, structures, sources...)."""

    def arx(self) -> ArxModel:
        """The model as :class:`bench.identify.arx.ArxModel` (loss and N from the file when present)."""
        return ArxModel(
            a=np.asarray(self.a, dtype=float),
            b=np.asarray(self.b, dtype=float),
            nk=self.nk,
            loss=float(self.extra.get("loss_v", math.nan)),
            n_samples=int(self.extra.get("n_estimation", 0)),
        )

    def to_json_dict(self) -> dict[str, Any]:
        """The model file's JSON object (plain Python values, numbers as they are; see :func:`json_body`)."""
        body: dict[str, Any] = {"format": FORMAT, "format_version": FORMAT_VERSION}
        body.update(
            na=self.na,
            nb=self.nb,
            nk=self.nk,
            a=list(self.a),
            b=list(self.b),
            ts=self.ts,
            output=self.output,
            output_unit=self.output_unit,
            input=self.input,
            u_offset=self.u_offset,
            y_offset=self.y_offset,
            fit_pct=self.fit_pct,
            fpe=self.fpe,
        )
        for key, value in self.extra.items():
            body.setdefault(key, value)
        return body


def json_safe(value: Any) -> Any:
    """NaN and infinities become null (strict JSON); numpy scalars and arrays become plain values."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        return json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_body(model: ModelFile) -> dict[str, Any]:
    """The model file's JSON object as strict JSON accepts it (no NaN, no numpy types)."""
    result: dict[str, Any] = json_safe(model.to_json_dict())
    return result


def _number(body: Mapping[str, Any], key: str, where: str) -> float:
    value = body[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DataError(f"model file {where}: key {key!r} must be a finite number, got {value!r}")
    return float(value)


def _order(body: Mapping[str, Any], key: str, where: str, minimum: int) -> int:
    value = body[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise DataError(f"model file {where}: key {key!r} must be an integer >= {minimum}, got {value!r}")
    return value


def _coefficients(body: Mapping[str, Any], key: str, count: int, where: str) -> tuple[float, ...]:
    value = body[key]
    if not isinstance(value, list) or len(value) != count:
        raise DataError(f"model file {where}: key {key!r} must be a list of {count} numbers, got {value!r}")
    out = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise DataError(f"model file {where}: key {key!r} holds {item!r}, not a finite number")
        out.append(float(item))
    return tuple(out)


def model_from_dict(body: Mapping[str, Any], where: str = "<dict>") -> ModelFile:
    """Validate a decoded model JSON object; DataError naming the key that is missing or wrong."""
    if not isinstance(body, Mapping):
        raise DataError(f"model file {where}: expected a JSON object, got {type(body).__name__}")
    if body.get("format", FORMAT) != FORMAT:
        raise DataError(f"model file {where}: format {body.get('format')!r} is not {FORMAT!r}")
    missing = [key for key in REQUIRED_KEYS if key not in body]
    if missing:
        raise DataError(f"model file {where}: missing key(s) {', '.join(missing)}")
    na = _order(body, "na", where, 0)
    nb = _order(body, "nb", where, 1)
    nk = _order(body, "nk", where, 0)
    ts = _number(body, "ts", where)
    if ts <= 0.0:
        raise DataError(f"model file {where}: key 'ts' must be positive, got {ts!r}")
    fit_value = body["fit_pct"]
    fpe_value = body["fpe"]
    known = {
        "format",
        "format_version",
        *REQUIRED_KEYS,
        "output",
        "output_unit",
        "input",
        "u_offset",
        "y_offset",
    }
    return ModelFile(
        na=na,
        nb=nb,
        nk=nk,
        a=_coefficients(body, "a", na, where),
        b=_coefficients(body, "b", nb, where),
        ts=ts,
        fit_pct=math.nan if fit_value is None else _number(body, "fit_pct", where),
        fpe=math.nan if fpe_value is None else _number(body, "fpe", where),
        output=str(body.get("output", "y")),
        output_unit=str(body.get("output_unit", "")),
        input=str(body.get("input", "pwm")),
        u_offset=_number(body, "u_offset", where) if "u_offset" in body else 0.0,
        y_offset=_number(body, "y_offset", where) if "y_offset" in body else 0.0,
        extra={k: v for k, v in body.items() if k not in known},
    )
