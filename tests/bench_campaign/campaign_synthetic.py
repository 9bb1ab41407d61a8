"""Synthetic run databases (written through the real store) for report tests that need no device."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bench.records import TelemetrySample
from bench.report.reference import bank_from_registers, quantize_position_mm, simulate_step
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


def _reference_step(start_mm: float, target_mm: float, stretch: float) -> tuple[np.ndarray, ...]:
    """1 s at ``start_mm``, then the python-control reference step to ``target_mm``, slowed ``stretch``-fold:
    (position, setpoint, pwm)."""
    bank = bank_from_registers(REGISTERS, "position")
    resp = simulate_step(
        bank,
        "offset_free",
        ts_s=TS,
        initial=start_mm,
        reference=target_mm,
        duration_s=4.0,
        pwm_limit=255,
        quantize=quantize_position_mm,
    )
    y = np.interp(resp.time_s / stretch, resp.time_s, resp.output)
    pre = 100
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
