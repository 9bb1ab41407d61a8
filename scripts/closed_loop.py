"""The paper's closed-loop figures on a physical plant, with the firmware's valve handling calibrated by
measurement: Table 1 and 2 over sweeps of steps, Table 3, and Figures 16-17 against the linear plant.

Everything runs in-process: the Python firmware (``emulator.firmware.board.Board``) ticking a plant, as
the emulator does, with the paper's gain banks (the board's defaults) and the offset-free law. The
experiments follow the paper campaign's plans (``bench/experiments``): hold the start for 2 s (position
mode; clamped experiments then clamp and hold the start force for 2 s), 1 s recorded before the step, and
the same metrics (``bench.report.metrics``). Each experiment starts from a new plant and a new board.

Valve handling (:func:`measure_valve_handling`): what a calibration on the real board would find using only
what the board offers (open-loop PWM, the encoder, the force ADC; no clamp, no plant parameters):

- dead zone: the largest duty after which the force reading has not moved from rest (free rod at
  mid-stroke, vented chambers, 0.5 s per duty, both directions);
- the static speed characteristic: the steady encoder speed at each duty through mid-stroke, both
  directions, each stroke started from the opposite end stop after pressing into it at full PWM (so the
  exhausting chamber starts at supply pressure, as in continuous motion: out of vented chambers the rod
  lunges); the position-mode knee (u_k, p_k) is the duty p_k at which the measured speed is eq (6)'s speed
  for the command u_k = 180 (the rule of the firmware's knee map, emulator/firmware/actuation.py);
- the position deadband (0.05 mm, 5 encoder counts) and the force-loop PWM dither are design choices, not
  measurements, and are kept.

Sweeps: Table 1 steps of 20, 50 and 80 mm extending and retracting around mid-stroke; Table 2 steps to 30,
60 and 90 N from 0 N and back to 0 N, the rod clamped at ``--clamp-mm``. A figure passes on the median;
the worst case is printed beside it.

Encoder plausibility: the firmware trips a SENSOR fault when the encoder moves more than
``ENCODER_JUMP_COUNTS`` (10 mm) in one tick. A plant whose speed comes from the air flow lunges faster than
1 m/s out of vented chambers (the exhausting chamber has no back-pressure yet), so ``--encoder-jump-counts``
runs the figures with another threshold: a prototype of the firmware change that lets the check allow the
fastest physical motion (the firmware itself is not changed).

Usage: ``python3 scripts/closed_loop.py [--params FILE] [--clamp-mm 30] [--encoder-jump-counts 3000]
[--json]`` (about a minute).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.report.metrics import StepMetrics, deflection_metrics, step_metrics
from emulator.firmware import safety
from emulator.firmware.board import Board
from emulator.plant import LinearParams, load_params, make_plant
from emulator.plant.base import Plant
from emulator.plant.physical_params import PhysicalParams
from protocol.constants import PWM_MAX, TICK_PERIOD_S, FaultBit, Mode
from protocol.registers import by_name
from protocol.values import to_raw

FloatArray = npt.NDArray[np.float64]

SETTLE_S = 2.0
PRE_S = 1.0
POSITION_STEP_S = 5.0
FORCE_STEP_S = 4.0
MID_STROKE_MM = 100.0
POSITION_SWEEP_MM = (20.0, 50.0, 80.0)
FORCE_SWEEP_N = (30.0, 60.0, 90.0)
DEFAULT_CLAMP_MM = 30.0
TABLE3_KS = (0.5, 1.0, 2.0)
TABLE3_MASS_KG = 3.0
TABLE3_APPLY_S = 2.0
TABLE3_REMOVE_S = 12.0
TABLE3_DURATION_S = 18.0
COMPLIANCE_KS = (2.0, 1.0, 0.5)
COMPLIANCE_START_MM = 50.0
COMPLIANCE_TARGET_MM = 100.0
COMPLIANCE_DURATION_S = 18.0
KI = 0.1

PAPER = {
    "table1": {"rise_s": 0.80, "settling_s": 1.12, "ess_pct": 0.03},
    "table2": {"rise_s": 0.3616, "settling_s": 0.935, "ess_pct": 0.08},
    "table3": {0.5: 58.23, 1.0: 29.01, 2.0: 16.80},
}
TOLERANCE = {"median": 0.30, "worst": 0.50, "table3": 0.10, "ess_pct": 0.1}

KNEE_COMMAND = 180
"""The command of the position-mode knee; its duty is measured (module docstring)."""
DEADBAND_MM = 0.05
DEADZONE_PROBE_S = 0.5
DEADZONE_THRESHOLD_COUNTS = 2
"""Force ADC counts (1.7 N) a duty must move the reading by to count as opening the valve."""
SPEED_DUTIES = (45, 50, 55, 60, 70, 80, 90, 100, 120, 140, 170, 200, 255)
PRESS_S = 1.5
SPEED_WINDOW_MM = 30.0
SPEED_TIMEOUT_S = 6.0
EQ6_SPEED_MM_S_PER_COUNT = 0.0061036  # velocity gain of eq 6: B(1)/A'(1) per sample, as mm/s per count
"""Eq (6)'s velocity gain in mm/s per PWM count (B(1)/A'(1) with the near-1 pole divided out, per Ts)."""


def _addr(name: str) -> int:
    return by_name(name).address


def _write(board: Board, values: Mapping[str, float]) -> None:
    pairs = [(_addr(k), int(v) if k == "MODE" else to_raw(k, v)) for k, v in values.items()]
    issue = board.write(pairs)
    if issue is not None:
        raise RuntimeError(f"board refused {dict(values)}: {issue}")


@dataclass(frozen=True)
class ValveHandling:
    """Firmware valve-handling registers found by measurement, and the measurements behind them."""

    deadzone_pwm: int
    knee_command: int
    knee_pwm: int
    deadband_mm: float
    force_dither: int
    speed_curve: tuple[tuple[int, float, float], ...]
    """(duty, extending speed, retracting speed) in mm/s."""

    def registers(self) -> dict[str, float]:
        """The register values (engineering units) to write."""
        return {
            "PWM_DEADZONE": self.deadzone_pwm,
            "POSITION_KNEE_COMMAND": self.knee_command,
            "POSITION_KNEE_PWM": self.knee_pwm,
            "POSITION_DEADBAND": self.deadband_mm,
            "FORCE_PWM_DITHER": self.force_dither,
        }


class Rig:
    """A board ticking a plant, recording (t, position, force, pwm) as the board sees them."""

    def __init__(self, plant: Plant, registers: Mapping[str, float]) -> None:
        self.plant = plant
        self.board = Board(0x10, registers={"WATCHDOG_MS": 0})
        _write(self.board, registers)
        self.board.observe(plant)
        self.tick = 0
        self.log: list[tuple[float, float, float, int]] = []

    def run_s(self, seconds: float) -> None:
        board, plant = self.board, self.plant
        for _ in range(round(seconds / TICK_PERIOD_S)):
            board.tick(plant)
            self.tick += 1
            self.log.append((self.tick * TICK_PERIOD_S, board.position_mm, board.force_n, board.pwm_applied))

    @property
    def t_s(self) -> float:
        return self.tick * TICK_PERIOD_S

    def record(self, since_s: float) -> FloatArray:
        a = np.array(self.log)
        return a[a[:, 0] > since_s + 1e-9]


def _open_loop(rig: Rig, duty: int) -> None:
    _write(rig.board, {"PWM_OPEN_LOOP": duty, "MODE": int(Mode.OPEN_LOOP)})


def _new_physical(params: PhysicalParams) -> Plant:
    return make_plant("nonlinear", params)


# -- valve handling by measurement -------------------------------------------------------------------
def measure_deadzone(params: PhysicalParams) -> int:
    """The largest duty that leaves the force reading where it rests (module docstring), both directions."""
    found = []
    for sign in (1, -1):
        last_closed = 0
        for duty in range(20, 80):
            rig = Rig(_new_physical(params), {"SOFT_MIN": 0.0, "SOFT_MAX": 200.0})
            rig.run_s(0.2)
            rest = rig.board.force_count
            _open_loop(rig, sign * duty)
            rig.run_s(DEADZONE_PROBE_S)
            moved = max(abs(rig.board.force_count - rest), 0)
            if moved < DEADZONE_THRESHOLD_COUNTS:
                last_closed = duty
            else:
                break
        found.append(last_closed)
    return max(found)


def measure_speed_curve(
    params: PhysicalParams, duties: Sequence[int] = SPEED_DUTIES
) -> list[tuple[int, float, float]]:
    """(duty, extending, retracting speed mm/s): the encoder speed over SPEED_WINDOW_MM around mid-stroke
    at each open-loop duty, each stroke started from the opposite end stop after PRESS_S of full PWM into
    it (the chamber that then exhausts is at supply pressure, as in continuous motion)."""
    out = []
    lo, hi = MID_STROKE_MM - 0.5 * SPEED_WINDOW_MM, MID_STROKE_MM + 0.5 * SPEED_WINDOW_MM
    for duty in duties:
        speeds = []
        for sign in (1, -1):
            rig = Rig(_new_physical(params), {"SOFT_MIN": 0.0, "SOFT_MAX": 200.0})
            _open_loop(rig, -sign * PWM_MAX)
            rig.run_s(PRESS_S)
            _open_loop(rig, sign * duty)
            t0 = rig.t_s
            while rig.t_s - t0 < SPEED_TIMEOUT_S:
                rig.run_s(TICK_PERIOD_S)
                x = rig.board.position_mm
                if (sign > 0 and x >= hi) or (sign < 0 and x <= lo):
                    break
            a = rig.record(t0)
            inside = (a[:, 1] >= lo) & (a[:, 1] <= hi)
            if np.count_nonzero(inside) < 3:
                speeds.append(0.0)
                continue
            speeds.append(abs(float(np.polyfit(a[inside, 0], a[inside, 1], 1)[0])))
        out.append((duty, speeds[0], speeds[1]))
    return out


def knee_from_speed_curve(curve: Sequence[tuple[int, float, float]], deadzone: int) -> int:
    """The duty at which the mean measured speed equals eq (6)'s speed for KNEE_COMMAND (linear
    interpolation of the curve), kept within the firmware's valid range dz < p_k < 255."""
    target = EQ6_SPEED_MM_S_PER_COUNT / TICK_PERIOD_S * KNEE_COMMAND
    duties = np.array([d for d, _, _ in curve], dtype=float)
    speed = np.array([0.5 * (e + r) for _, e, r in curve])
    if speed.max() < target:
        return PWM_MAX - 1
    k = int(np.argmax(speed >= target))
    if k == 0:
        return max(deadzone + 1, int(duties[0]))
    d = duties[k - 1] + (target - speed[k - 1]) * (duties[k] - duties[k - 1]) / (speed[k] - speed[k - 1])
    return int(min(PWM_MAX - 1, max(deadzone + 1, round(d))))


def measure_valve_handling(params: PhysicalParams) -> ValveHandling:
    """The firmware's valve-handling registers as a measurement on the board finds them (module doc)."""
    deadzone = measure_deadzone(params)
    curve = measure_speed_curve(params)
    knee = knee_from_speed_curve(curve, deadzone)
    return ValveHandling(deadzone, KNEE_COMMAND, knee, DEADBAND_MM, 1, tuple(curve))


# -- experiments -----------------------------------------------------------------------------------------
def _baseline(a: FloatArray, column: int, t_step: float) -> float:
    sel = (a[:, 0] < t_step) & (a[:, 0] >= t_step - 0.5)
    return float(np.mean(a[sel, column]))


class Faulted(RuntimeError):
    """The board latched a safety fault during an experiment (the experiment cannot go on)."""


TRACES: dict[str, FloatArray] = {}
"""The recorded samples (t, position, force, pwm) of every experiment run, by label, for the plots."""


def _keep(label: str, record: FloatArray, t_event_s: float) -> None:
    trace = record.copy()
    trace[:, 0] -= t_event_s
    TRACES[label] = trace


def _faults(rig: Rig) -> None:
    if rig.board.faults:
        raise Faulted(f"fault {FaultBit(rig.board.faults)!r} at {rig.t_s:.2f} s")


def position_step(
    plant: Plant, registers: Mapping[str, float], start_mm: float, target_mm: float
) -> StepMetrics:
    """Table 1's experiment: hold start_mm, step the setpoint to target_mm, rod free."""
    rig = Rig(plant, registers)
    _write(rig.board, {"POSITION_SETPOINT": start_mm, "MODE": int(Mode.POSITION)})
    rig.run_s(SETTLE_S + PRE_S)
    t_step = rig.t_s
    _write(rig.board, {"POSITION_SETPOINT": target_mm})
    rig.run_s(POSITION_STEP_S - PRE_S)
    _faults(rig)
    a = rig.record(SETTLE_S)
    _keep(f"position {start_mm:g} -> {target_mm:g} mm", a, t_step)
    return step_metrics(
        a[:, 0], a[:, 1], t_step_s=t_step, initial=_baseline(a, 1, t_step), reference=target_mm
    )


def force_step(
    plant: Plant, registers: Mapping[str, float], clamp_mm: float, start_n: float, target_n: float
) -> StepMetrics:
    """Table 2's experiment: hold clamp_mm, clamp the rod, hold start_n, step the setpoint to target_n."""
    rig = Rig(plant, registers)
    _write(rig.board, {"POSITION_SETPOINT": clamp_mm, "MODE": int(Mode.POSITION)})
    rig.run_s(SETTLE_S)
    _faults(rig)
    plant.set_clamped(True)
    _write(rig.board, {"FORCE_SETPOINT": start_n, "MODE": int(Mode.FORCE)})
    rig.run_s(SETTLE_S + PRE_S)
    t_step = rig.t_s
    _write(rig.board, {"FORCE_SETPOINT": target_n})
    rig.run_s(FORCE_STEP_S - PRE_S)
    _faults(rig)
    a = rig.record(2 * SETTLE_S)
    _keep(f"force {start_n:g} -> {target_n:g} N", a, t_step)
    return step_metrics(
        a[:, 0], a[:, 2], t_step_s=t_step, initial=_baseline(a, 2, t_step), reference=target_n
    )


def compliance_mass(params: PhysicalParams, registers: Mapping[str, float], ks: float) -> dict[str, float]:
    """Table 3's experiment, mounted rod down: compliance at 100 mm, 3 kg hung at 2 s, removed at 12 s;
    the deflection read from the encoder samples (peak, and at 0.5 / 1 / 2 s after the mass event)."""
    mechanics = dataclasses.replace(params.mechanics, mounting="vertical")
    plant = _new_physical(dataclasses.replace(params, mechanics=mechanics))
    rig = Rig(plant, registers)
    _write(rig.board, {"POSITION_SETPOINT": MID_STROKE_MM, "MODE": int(Mode.POSITION)})
    rig.run_s(SETTLE_S)
    values = {"KS": ks, "KI": KI, "POSITION_SETPOINT": MID_STROKE_MM, "MODE": int(Mode.COMPLIANCE)}
    _write(rig.board, values)
    rig.run_s(SETTLE_S + TABLE3_APPLY_S)
    t_on = rig.t_s
    plant.set_payload_kg(TABLE3_MASS_KG)
    rig.run_s(TABLE3_REMOVE_S - TABLE3_APPLY_S)
    t_off = rig.t_s
    plant.set_payload_kg(0.0)
    rig.run_s(TABLE3_DURATION_S - TABLE3_REMOVE_S)
    _faults(rig)
    a = rig.record(2 * SETTLE_S)
    _keep(f"mass ks {ks:g}", a, t_on)
    d = deflection_metrics(a[:, 0], a[:, 1], t_event_s=t_on, t_end_s=t_off, delays_s=(0.5, 1.0, 2.0))
    return {
        "peak_mm": d.peak_mm,
        "peak_time_s": d.peak_time_s,
        **{f"at_{k:g}_s_mm": v for k, v in d.at_delay_mm.items()},
    }


def compliance_free(plant: Plant, registers: Mapping[str, float], ks: float) -> dict[str, float]:
    """Figures 16-17: compliance holding 50 mm, then its target steps to 100 mm (no mass). The time to
    reach 90 % of the way (the response is read from the samples), the rise time, and the mean force
    during the approach (its sign is the sign of ks (x_d - x): positive, pushing towards the target)."""
    rig = Rig(plant, registers)
    _write(rig.board, {"POSITION_SETPOINT": COMPLIANCE_START_MM, "MODE": int(Mode.POSITION)})
    rig.run_s(SETTLE_S)
    values = {"KS": ks, "KI": KI, "POSITION_SETPOINT": COMPLIANCE_START_MM, "MODE": int(Mode.COMPLIANCE)}
    _write(rig.board, values)
    rig.run_s(SETTLE_S + PRE_S)
    t_step = rig.t_s
    _write(rig.board, {"POSITION_SETPOINT": COMPLIANCE_TARGET_MM})
    rig.run_s(COMPLIANCE_DURATION_S - PRE_S)
    _faults(rig)
    a = rig.record(2 * SETTLE_S)
    _keep(f"compliance ks {ks:g} " + type(plant).__name__, a, t_step)
    after = a[a[:, 0] >= t_step]
    frac = (after[:, 1] - COMPLIANCE_START_MM) / (COMPLIANCE_TARGET_MM - COMPLIANCE_START_MM)
    reached = np.nonzero(frac >= 0.9)[0]
    t90 = float(after[reached[0], 0] - t_step) if reached.size else math.inf
    approach = after[: reached[0] + 1] if reached.size else after
    m = step_metrics(
        a[:, 0], a[:, 1], t_step_s=t_step, initial=COMPLIANCE_START_MM, reference=COMPLIANCE_TARGET_MM
    )
    return {"t90_s": t90, "rise_s": m.rise_s, "approach_mean_force_n": float(np.mean(approach[:, 2]))}


# -- the figures ------------------------------------------------------------------------------------------
def position_sweep() -> list[tuple[float, float]]:
    """Table 1's sweep: (start, target) of 20, 50 and 80 mm steps extending and retracting about 100 mm."""
    out = []
    for amp in POSITION_SWEEP_MM:
        lo, hi = MID_STROKE_MM - 0.5 * amp, MID_STROKE_MM + 0.5 * amp
        out += [(lo, hi), (hi, lo)]
    return out


def force_sweep() -> list[tuple[float, float]]:
    """Table 2's sweep: (start, target) from 0 N to 30, 60 and 90 N and back."""
    out = []
    for level in FORCE_SWEEP_N:
        out += [(0.0, level), (level, 0.0)]
    return out


def _step_row(start: float, target: float, m: StepMetrics) -> dict[str, Any]:
    return {
        "start": start,
        "target": target,
        "rise_s": m.rise_s,
        "settling_s": m.settling_s,
        "overshoot_pct": m.overshoot_pct,
        "ess_pct": m.ess_pct,
    }


def _summary(rows: list[dict[str, Any]], paper: Mapping[str, float]) -> dict[str, Any]:
    out: dict[str, Any] = {"steps": rows}
    for key in ("rise_s", "settling_s"):
        values = [r[key] for r in rows]
        finite = [v for v in values if math.isfinite(v)]
        median = statistics.median(finite) if len(finite) == len(values) else math.inf
        worst = max(values, key=lambda v: abs(v / paper[key] - 1.0) if math.isfinite(v) else math.inf)
        out[key] = {"median": median, "worst": worst, "paper": paper[key]}
    ess = [r["ess_pct"] for r in rows]
    out["ess_pct_max"] = max(ess) if all(math.isfinite(e) for e in ess) else math.inf
    return out


def _guarded(run: Any) -> dict[str, Any]:
    """The experiment's figures, or its fault (its figures NaN) when the board tripped."""
    try:
        return dict(run())
    except Faulted as exc:
        return {"fault": str(exc), "peak_mm": math.nan, "t90_s": math.nan, "approach_mean_force_n": math.nan}


def _guarded_step(run: Any, start: float, target: float) -> dict[str, Any]:
    try:
        return _step_row(start, target, run())
    except Faulted as exc:
        row: dict[str, Any] = {"start": start, "target": target, "fault": str(exc)}
        row.update({k: math.nan for k in ("rise_s", "settling_s", "overshoot_pct", "ess_pct")})
        return row


def figures(params: PhysicalParams, registers: Mapping[str, float], clamp_mm: float) -> dict[str, Any]:
    """Every closed-loop figure on ``params`` with ``registers`` (a JSON-ready mapping)."""
    t1 = [
        _guarded_step(lambda s=s, t=t: position_step(_new_physical(params), registers, s, t), s, t)
        for s, t in position_sweep()
    ]
    t2 = [
        _guarded_step(lambda s=s, t=t: force_step(_new_physical(params), registers, clamp_mm, s, t), s, t)
        for s, t in force_sweep()
    ]
    t3 = {ks: _guarded(lambda ks=ks: compliance_mass(params, registers, ks)) for ks in TABLE3_KS}
    linear_regs = {"PWM_DEADZONE": 0, "FORCE_LIMIT": 0}
    fig16 = {
        ks: {
            "experiment": _guarded(lambda ks=ks: compliance_free(_new_physical(params), registers, ks)),
            "simulation": compliance_free(make_plant("linear", LinearParams()), linear_regs, ks),
        }
        for ks in COMPLIANCE_KS
    }
    return {
        "registers": dict(registers),
        "clamp_mm": clamp_mm,
        "table1": _summary(t1, PAPER["table1"]),
        "table2": _summary(t2, PAPER["table2"]),
        "table3": t3,
        "fig16_17": fig16,
    }


def verdicts(result: Mapping[str, Any]) -> list[tuple[str, str, str, str]]:
    """(figure, paper, ours, verdict) rows against the targets (module docstring)."""

    def ok(flag: bool) -> str:
        return "green" if flag else "red"

    rows = []
    for table in ("table1", "table2"):
        name = "Table 1" if table == "table1" else "Table 2"
        for key in ("rise_s", "settling_s"):
            s = result[table][key]
            med, worst, paper = s["median"], s["worst"], s["paper"]
            good = (
                abs(med / paper - 1) <= TOLERANCE["median"] and abs(worst / paper - 1) <= TOLERANCE["worst"]
            )
            rows.append((f"{name} {key} median / worst", f"{paper:g}", f"{med:.2f} / {worst:.2f}", ok(good)))
        ess = result[table]["ess_pct_max"]
        rows.append(
            (f"{name} e_ss, every step", "< 0.1 %", f"max {ess:.3f} %", ok(ess < TOLERANCE["ess_pct"]))
        )
    for ks, paper in PAPER["table3"].items():
        peak = result["table3"][ks]["peak_mm"]
        rows.append(
            (
                f"Table 3 peak deflection ks {ks:g}",
                f"{paper:.2f} mm",
                f"{peak:.2f} mm",
                ok(abs(peak / paper - 1) <= TOLERANCE["table3"]),
            )
        )
    f = result["fig16_17"][0.5]
    slower = bool(f["experiment"]["t90_s"] > f["simulation"]["t90_s"])
    rows.append(
        (
            "Fig 16-17: ks 0.5 slower than simulation (t90)",
            "true",
            f"{slower} ({f['experiment']['t90_s']:.2f} vs {f['simulation']['t90_s']:.2f} s)",
            ok(slower),
        )
    )
    pushes = all(result["fig16_17"][ks]["experiment"]["approach_mean_force_n"] > 0.0 for ks in COMPLIANCE_KS)
    rows.append(("Fig 16: force pushes towards the target", "true", str(pushes), ok(pushes)))
    return rows


def table(rows: list[tuple[str, str, str, str]]) -> str:
    """A markdown table of verdict rows."""
    lines = ["| figure | paper | ours | verdict |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return "\n".join(lines)


def plot(plot_dir: Path) -> list[Path]:
    """PNG figures of the recorded experiments (TRACES): the step sweeps, Table 3 and Figures 16-17."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot_dir.mkdir(parents=True, exist_ok=True)
    groups = {
        "closed_loop_position_steps": ("position ", 1, "position (mm)", "Table 1 sweep: position steps"),
        "closed_loop_force_steps": ("force ", 2, "force (N)", "Table 2 sweep: force steps, rod clamped"),
        "closed_loop_table3": (
            "mass ",
            1,
            "position (mm)",
            "Table 3: 3 kg hung at t = 0, compliance at 100 mm",
        ),
        "closed_loop_compliance": (
            "compliance ",
            1,
            "position (mm)",
            "Figures 16-17: compliance 50 -> 100 mm",
        ),
    }
    paths = []
    for name, (prefix, column, ylabel, title) in groups.items():
        fig, (ax, ax_u) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, height_ratios=(3, 1))
        for label, trace in TRACES.items():
            if label.startswith(prefix):
                keep = trace[:, 0] >= -0.5
                line = ax.plot(trace[keep, 0], trace[keep, column], lw=1.0, label=label)[0]
                ax_u.plot(trace[keep, 0], trace[keep, 3], lw=0.6, color=line.get_color())
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
        ax_u.set_ylabel("PWM")
        ax_u.set_xlabel("time from the step / event (s)")
        ax_u.grid(alpha=0.3)
        fig.tight_layout()
        path = plot_dir / f"{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, help="plant parameter file (TOML/JSON); default: built-in")
    parser.add_argument("--clamp-mm", type=float, default=DEFAULT_CLAMP_MM, help="Table 2 clamp position")
    parser.add_argument(
        "--encoder-jump-counts",
        type=int,
        default=safety.ENCODER_JUMP_COUNTS,
        help="the firmware's encoder plausibility limit per tick (prototype of a firmware change)",
    )
    parser.add_argument("--plot-dir", type=Path, help="write PNG figures of the experiments here")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON only")
    args = parser.parse_args(argv)
    safety.ENCODER_JUMP_COUNTS = args.encoder_jump_counts
    params = load_params(args.params) if args.params else PhysicalParams()
    handling = measure_valve_handling(params)
    result = figures(params, handling.registers(), args.clamp_mm)
    result["valve_handling"] = dataclasses.asdict(handling)
    result["encoder_jump_counts"] = args.encoder_jump_counts
    if args.json:
        print(json.dumps(result, default=str))
        return 0
    print("valve handling measured:", json.dumps(handling.registers()))
    print(table(verdicts(result)))
    if args.plot_dir:
        for path in plot(args.plot_dir):
            print(f"wrote {path}")
    print(json.dumps(result, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
