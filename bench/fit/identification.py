"""``pneumo-bench identify`` in process: the same pilot, excitations and fit on a replay.

The workflow (:mod:`bench.workflows.identification`) runs its plans through the executor and reads them
back from ``ident.db``; here the same plans run on a :class:`emulator.replay.Replay` (:func:`bench.fit.
inprocess.run_plan`) and the same records are cut from the samples (:func:`bench.workflows.loaders.
record_from_arrays`), then fitted by the same call (:func:`bench.identify.pipeline.identify` with the
workflow's structures, criterion and operating-point removal). What comes out are the figures the paper
compares (eq 6 and eq 7): :class:`IdentifiedModel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.experiments.ident_plans import pilot_square_plan
from bench.experiments.plan import Plan
from bench.fit.inprocess import first_fault, run_plan
from bench.identify.arx import dc_gain, poles, velocity_gain
from bench.identify.data import IdentData
from bench.identify.errors import DataError
from bench.identify.pilot_rates import PilotError, half_period_rates, pilot_rates
from bench.identify.pipeline import Identification, identify
from bench.identify.structures import parse_structures
from bench.report.runs import RunData
from bench.workflows import identification as wf
from bench.workflows.loaders import record_from_arrays
from emulator.replay import Replay
from protocol.constants import PWM_MAX, TICK_PERIOD_S, Mode


class IdentificationFailed(RuntimeError):
    """The excitation tripped a fault, left the stroke or gave nothing to fit."""


@dataclass(frozen=True)
class IdentifiedModel:
    """An identified ARX model's figures against the paper's (eq 6: velocity gain at PWM 255 in mm/s, the
    velocity pole; eq 7: DC gain in N per count, the dominant pole), with the validation fit (eq 5)."""

    kind: str
    structure: str
    fit_pct: float
    gain: float
    """Position: velocity gain in mm/s at PWM 255; force: DC gain in N per count."""
    pole: float
    """Position: the velocity pole (the larger of the poles other than the integrator); force: the
    dominant pole."""
    integrator_pole: float = math.nan
    a: tuple[float, ...] = ()
    b: tuple[float, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "structure": self.structure,
            "fit_pct": self.fit_pct,
            "gain": self.gain,
            "pole": self.pole,
            "integrator_pole": self.integrator_pole,
            "a": list(self.a),
            "b": list(self.b),
        }


def _ticks(run: RunData) -> np.ndarray:
    return np.rint(run.time_s / TICK_PERIOD_S).astype(np.int64)


def _record(run: RunData, output: str, mode: int, skip_ticks: int = 0) -> IdentData:
    return record_from_arrays(
        _ticks(run),
        np.asarray(run.pwm, dtype=float),
        np.asarray(run.signal(output.split("_")[0]), dtype=float),
        run.mode,
        ts_s=TICK_PERIOD_S,
        output=output,
        mode=mode,
        skip_ticks=skip_ticks,
        source=run.key,
    )


def _checked(replay: Replay, plan: Plan, registers: dict[str, float], role: str) -> RunData:
    run = run_plan(replay, plan, registers, key=role, experiment=plan.kind)
    faults = first_fault(run)
    if run.status != "completed" or faults:
        raise IdentificationFailed(f"the {role} run latched {faults or getattr(run, 'error', run.status)}")
    low, high = replay.read("SOFT_MIN") * 0.01, replay.read("SOFT_MAX") * 0.01
    if run.position_mm.size and (run.position_mm.min() < low or run.position_mm.max() > high):
        raise IdentificationFailed(f"the {role} run left the soft limits {low:g}..{high:g} mm")
    return run


def pilot_ratio(replay: Replay, registers: dict[str, float]) -> float:
    """The retract ratio the workflow's pilot measures (:func:`bench.workflows.identification.run_pilot`)."""
    ratio = float(wf.IDENT_PILOT["retract_ratio"])
    for attempt in range(wf.IDENT_PILOT_RUNS):
        params = {**wf.IDENT_PILOT, "retract_ratio": ratio}
        run = _checked(replay, pilot_square_plan(**params, on_board=True), registers, "pilot")
        record = _record(run, "position_mm", int(Mode.EXCITATION))
        halves = []
        for segment in record.segments:
            halves += half_period_rates(
                segment.y,
                segment.u,
                record.ts_s,
                steady_fraction=wf.IDENT_PILOT_STEADY_FRACTION,
                min_samples=wf.IDENT_PILOT_MIN_SAMPLES,
            )
        lo, hi = wf.IDENT_SQUARE_BURSTS["half_period_s"]
        try:
            rates = pilot_rates(
                halves,
                extend_time_s=(lo + hi) / 2.0,
                min_rate_mm_s=wf.IDENT_PILOT_MIN_RATE_MM_S,
                ratio_range=wf.IDENT_PILOT_RATIO_RANGE,
                min_halves=wf.IDENT_PILOT_MIN_HALVES,
            )
        except PilotError as exc:
            raise IdentificationFailed(f"pilot: {exc}") from None
        measured = float(rates.retract_ratio)
        done = abs(measured / ratio - 1.0) <= wf.IDENT_PILOT_RERUN_FRACTION
        ratio = measured
        if done or attempt == wf.IDENT_PILOT_RUNS - 1:
            break
    return ratio


def _model(kind: str, ident: Identification) -> IdentifiedModel:
    model = ident.chosen.model
    p = poles(model)
    st = ident.chosen.structure
    structure = f"{st.na}-{st.nb}-{st.nk}"
    if kind == "position":
        k = int(np.argmin(np.abs(p - 1.0)))
        rest = np.delete(p, k)
        velocity_pole = float(np.max(np.real(rest))) if rest.size else math.nan
        gain = velocity_gain(model) * PWM_MAX / TICK_PERIOD_S
        return IdentifiedModel(
            kind,
            structure,
            float(ident.chosen.fit_pct),
            gain,
            velocity_pole,
            float(np.real(p[k])),
            tuple(model.a),
            tuple(model.b),
        )
    try:
        gain = dc_gain(model)
    except ValueError:  # the identified force model integrates (a pole at z = 1): its gain is unbounded
        gain = math.inf
    return IdentifiedModel(
        kind,
        structure,
        float(ident.chosen.fit_pct),
        gain,
        float(np.real(p[0])),
        math.nan,
        tuple(model.a),
        tuple(model.b),
    )


def identify_model(replay: Replay, kind: str, registers: dict[str, float] | None = None) -> IdentifiedModel:
    """``pneumo-bench identify --model kind`` (the workflow's defaults) on ``replay``: its figures."""
    options = wf.IdentifyOptions(model=kind, registers=dict(registers or {}))
    regs = dict(registers or {})
    ratio = pilot_ratio(replay, regs) if kind == "position" else None
    plans = wf.excitation_plans(options, ratio)
    spec = wf.MODELS[kind]
    estimation, validation = (
        _record(_checked(replay, plan, regs, role), spec["output"], plans.mode, plans.skip_ticks)
        for plan, role in ((plans.estimation, "estimation"), (plans.validation, "validation"))
    )
    try:
        ident = identify(
            estimation,
            parse_structures(options.structures),
            detrend=spec["detrend"],
            estimation_fraction=options.estimation_fraction,
            criterion=options.select,
            validation=validation,
        )
    except (DataError, ValueError) as exc:
        raise IdentificationFailed(f"{kind} fit: {exc}") from None
    return _model(kind, ident)
