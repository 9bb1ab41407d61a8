"""Synthetic run databases (written through the real store) for report tests that need no device."""

from __future__ import annotations

import functools
import itertools
from pathlib import Path
from typing import Any

import numpy as np

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.schema import RunSpec
from bench.records import TelemetrySample
from bench.report.reference import (
    ReferenceResponse,
    bank_from_registers,
    quantize_force_n,
    quantize_position_mm,
    simulate_step,
)
from bench.store import RunStore, SampleWriter
from protocol.constants import DeviceKind, Mode
from protocol.registers import registers

TS = 0.01
BOARD = 0x10
REGISTERS: dict[str, float] = {
    r.name: r.default * r.scale for r in registers(DeviceKind.ACTUATOR) if r.readable
}
"""Every actuator register at its default: the paper's gains, offset-free law, no dead-zone compensation."""


def write_run(
    path: Path,
    *,
    column: str,
    experiment: str,
    kind: str,
    params: dict[str, Any],
    position_mm: np.ndarray,
    setpoint: np.ndarray,
    pwm: np.ndarray | None = None,
    force_n: np.ndarray | None = None,
    events: list[dict[str, Any]] | None = None,
    variant: str = "",
    start_tick: int = 1000,
) -> Path:
    n = position_mm.size
    pwm = np.zeros(n) if pwm is None else pwm
    force_n = np.zeros(n) if force_n is None else force_n
    key = f"{column}/{experiment}{f'[{variant}]' if variant else ''}/r1"
    meta = {
        "run": {
            "key": key,
            "column": column,
            "experiment": experiment,
            "kind": kind,
            "variant": variant,
            "repeat": 1,
            "params": params,
        },
        "boards": {"0x10": {"registers": REGISTERS}},
        "plant": "linear" if column == "simulation" else "nonlinear",
    }
    with RunStore.create(path) as store:
        run_id = store.start_run(experiment, meta, tick_s=TS, start_tick=start_tick)
        with SampleWriter(path, run_id, tick_s=TS, start_tick=start_tick) as writer:
            for i in range(n):
                tick = start_tick + i
                writer.add(
                    TelemetrySample(
                        BOARD,
                        tick,
                        float(position_mm[i]),
                        float(force_n[i]),
                        int(pwm[i]),
                        float(setpoint[i]),
                        int(Mode.POSITION),
                        1,
                        0,
                        tick % 256,
                    )
                )
        store.finish_run(run_id, "completed", extra_metadata={"events": events or []})
    return path


@functools.cache
def _reference(start: float, target: float, quantity: str, after_s: float) -> ReferenceResponse:
    """The python-control reference step (cached: the synthetic runs of many tests share a few steps)."""
    return simulate_step(
        bank_from_registers(REGISTERS, quantity),
        "offset_free",
        ts_s=TS,
        initial=start,
        reference=target,
        duration_s=after_s,
        pwm_limit=255,
        quantize=quantize_position_mm if quantity == "position" else quantize_force_n,
    )


def _reference_step(
    start: float,
    target: float,
    stretch: float,
    *,
    quantity: str = "position",
    after_s: float = 4.0,
    pre_s: float = 1.0,
) -> tuple[np.ndarray, ...]:
    """``pre_s`` at ``start``, then the python-control reference step to ``target`` (position or force),
    slowed ``stretch``-fold, for ``after_s``: (signal, setpoint, pwm)."""
    resp = _reference(start, target, quantity, after_s)
    y = np.interp(resp.time_s / stretch, resp.time_s, resp.output)
    start_mm, target_mm = start, target
    pre = round(pre_s / TS)
    position = np.concatenate([np.full(pre, start_mm), y])
    setpoint = np.concatenate([np.full(pre, start_mm), np.full(y.size, target_mm)])
    pwm = np.concatenate([np.zeros(pre), resp.pwm])
    return position, setpoint, pwm


def position_step_run(path: Path, column: str, *, stretch: float = 1.0) -> Path:
    """A 50 -> 150 mm step after 1 s: the python-control reference itself, optionally slowed in time."""
    position, setpoint, pwm = _reference_step(50.0, 150.0, stretch)
    return write_run(
        path,
        column=column,
        experiment="position_step",
        kind="position_step",
        params={"start_mm": 50.0, "target_mm": 150.0},
        position_mm=position,
        setpoint=setpoint,
        pwm=pwm,
    )


def sweep_step_run(
    path: Path, column: str, step_mm: float, *, stretch: float = 1.0, stall: bool = False
) -> Path:
    """One run of a position_step_sweep about 100 mm: the reference step slowed ``stretch``-fold, or one that
    stalls half way (``stall``: never rises to 90 %, never settles)."""
    start, target = 100.0 - step_mm / 2, 100.0 + step_mm / 2
    position, setpoint, pwm = _reference_step(start, target, stretch)
    if stall:
        position = (
            np.minimum(position, start + 0.5 * step_mm)
            if step_mm > 0
            else np.maximum(position, start + 0.5 * step_mm)
        )
    return write_run(
        path,
        column=column,
        experiment="position_sweep",
        kind="position_step_sweep",
        params={"around_mm": 100.0, "step_mm": step_mm},
        position_mm=position,
        setpoint=setpoint,
        pwm=pwm,
        variant=f"step_mm={step_mm:g}",
    )


def compliance_run(path: Path, column: str, ks: float, tau_s: float, force_n: float) -> Path:
    """Compliance towards 100 mm from 50 mm: the target steps at 1 s and the rod approaches it as
    1 - exp(-t / tau_s); the force reads ``force_n`` during the approach."""
    t = np.arange(1500) * TS
    since = np.clip(t - 1.0, 0.0, None)
    x = 50.0 + 50.0 * (1.0 - np.exp(-since / tau_s))
    return write_run(
        path,
        column=column,
        experiment="compliance",
        kind="compliance",
        params={"ks_n_per_mm": ks, "start_mm": 50.0, "target_mm": 100.0, "ki": 0.1},
        position_mm=x,
        setpoint=np.where(t >= 1.0, 100.0, 50.0),
        force_n=np.where(t >= 1.0, force_n, 0.0),
        events=[{"label": "target step", "time_s": 1.0}],
        variant=f"ks_n_per_mm={ks:g}",
    )


SAG_HOLD_S = 0.5
"""The synthetic sag holds its peak this long after the mass event, then decays with tau = ks / kI."""


def sag_mm(since_event_s: np.ndarray, ks: float, peak_mm: float, ki: float = 0.1) -> np.ndarray:
    """The synthetic deflection: ``peak_mm`` for SAG_HOLD_S, then exp(-(s - SAG_HOLD_S) kI / ks)."""
    decay = np.exp(-np.clip(since_event_s - SAG_HOLD_S, 0.0, None) * ki / ks)
    return np.where(since_event_s < 0.0, 0.0, peak_mm * decay)


def mass_run(path: Path, ks: float, peak_mm: float) -> Path:
    """Compliance with a 3 kg mass at 2 s (removed at 12 s): the rod sags by ``peak_mm``, then recovers."""
    t = np.arange(1800) * TS
    x = 100.0 + sag_mm(t - 2.0, ks, peak_mm)
    x = np.where(t >= 12.0, 100.0, x)
    return write_run(
        path,
        column="experiment",
        experiment="compliance_mass",
        kind="compliance_mass",
        params={"ks_n_per_mm": ks, "mass_kg": 3.0, "target_mm": 100.0, "ki": 0.1},
        position_mm=x,
        setpoint=np.full_like(t, 100.0),
        events=[{"label": "mass on", "time_s": 2.0}, {"label": "mass off", "time_s": 12.0}],
        variant=f"ks_n_per_mm={ks:g}",
    )


def dip(position: np.ndarray, setpoint: np.ndarray, to_mm: float, samples: int = 30) -> np.ndarray:
    """``position`` with ``samples`` samples at ``to_mm`` shortly after the step (a rod that hits a stop)."""
    out = position.copy()
    first = int(np.argmax(setpoint != setpoint[0]))
    out[first + 10 : first + 10 + samples] = to_mm
    return out


def synthetic_run(
    path: Path,
    run: RunSpec,
    *,
    stretch: float = 1.0,
    dip_to_mm: float | None = None,
    offset: float = 0.0,
    stall: bool = False,
) -> Path:
    """The run ``run`` of a campaign (one of the step, sweep and multistep kinds), written as the campaign
    would have recorded it: the python-control reference response of its step, slowed ``stretch``-fold,
    ``offset`` short of each level at the end (a steady-state error), optionally with the rod at
    ``dip_to_mm`` for 30 samples after the step, or stalled half way (``stall``: it never rises, never
    settles)."""
    kind, p = run.experiment.kind, dict(run.params)
    quantity = "force" if kind.startswith("force") else "position"
    if kind == "position_step_sweep":
        start, target = p["around_mm"] - p["step_mm"] / 2, p["around_mm"] + p["step_mm"] / 2
    elif kind == "force_step_sweep":
        start = p["base_n"] if p["step_n"] > 0 else p["base_n"] - p["step_n"]
        start, target = start, start + p["step_n"]
    elif kind in ("position_step", "force_step"):
        unit = "mm" if quantity == "position" else "n"
        start, target = p[f"start_{unit}"], p[f"target_{unit}"]
    if kind.endswith("multistep"):
        unit = "mm" if quantity == "position" else "n"
        levels = [p[f"start_{unit}"], *p[f"levels_{unit}"]]
        parts = [np.full(round(p["pre_s"] / TS), levels[0])]
        sp = [np.full(parts[0].size, levels[0])]
        for a, b in itertools.pairwise(levels):
            y, _, _ = _reference_step(a, b, stretch, quantity=quantity, after_s=p["hold_s"] - TS, pre_s=0.0)
            y = y - offset * np.sign(b - a)
            parts.append(y)
            sp.append(np.full(y.size, b))
        signal, setpoint = np.concatenate(parts), np.concatenate(sp)
        pwm = np.zeros(signal.size)
    else:
        after = p["duration_s"] - p["pre_s"] - TS
        signal, setpoint, pwm = _reference_step(
            start, target, stretch, quantity=quantity, after_s=after, pre_s=p["pre_s"]
        )
        signal = signal - offset * np.sign(target - start) * (setpoint != setpoint[0])
        if stall:
            half = start + 0.5 * (target - start)
            signal = np.minimum(signal, half) if target > start else np.maximum(signal, half)
    if quantity == "position":
        position = signal if dip_to_mm is None else dip(signal, setpoint, dip_to_mm)
        force = np.zeros(signal.size)
    else:
        position, force = np.full(signal.size, float(p.get("clamp_mm", 30.0))), signal
    return write_run(
        path,
        column=run.column,
        experiment=run.experiment.name,
        kind=kind,
        params=p,
        position_mm=position,
        setpoint=setpoint,
        pwm=pwm,
        force_n=force,
        variant=run.variant,
    )


def results_folder(root: Path, campaign_toml: str, **per_run: dict[str, Any]) -> ResultsDir:
    """A campaign results folder as ``campaign run`` leaves it (campaign.toml, campaign.json, one database per
    run), its runs synthetic (:func:`synthetic_run`; ``per_run`` maps a run key to its keyword arguments)."""
    root.mkdir(parents=True, exist_ok=True)
    source = root / "campaign-source.toml"
    source.write_text(campaign_toml)
    spec = load_campaign(source)
    results = ResultsDir.create(root / "out", spec, None)
    for run in spec.runs():
        path = results.db_path(run)
        path.parent.mkdir(parents=True, exist_ok=True)
        synthetic_run(path, run, **per_run.get(run.key, {}))
    return results


SYNTHETIC_CAMPAIGN = """
[campaign]
name = "synthetic"
[columns.simulation]
plant = "linear"
[columns.experiment]
plant = "nonlinear"
[[experiment]]
name = "position_step"
kind = "position_step"
start_mm = 100.0
target_mm = 20.0
pre_s = 1.0
duration_s = 5.0
[[experiment]]
name = "position_sweep"
kind = "position_step_sweep"
columns = ["experiment"]
step_mm = [20.0, -20.0, 50.0, -50.0]
pre_s = 1.0
duration_s = 5.0
[[experiment]]
name = "position_multistep"
kind = "position_multistep"
columns = ["experiment"]
start_mm = 50.0
levels_mm = [100.0, 60.0]
hold_s = 3.0
pre_s = 1.0
[report]
table1 = "position_step"
table1_sweep = "position_sweep"
"""
"""A small campaign of Table 1's kinds (the table's step in both columns, a sweep and a multistep), for
synthetic results folders."""
