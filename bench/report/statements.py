"""The paper's qualitative observations on compliance control (Figures 16-17) checked as statements.

The paper reports no numbers for Figures 16 and 17; it says (section 7.2.1) that "when the value of ks is
small ... rise time is slow to achieve the target compared to the simulation", and its stiffness figure
shows the force following ks (x_d - x), i.e. pushing the rod towards the target while it approaches
(docs/paper.md, Compliance). Each observation is evaluated on the samples of the compliance experiment and
reported true or false with the numbers behind it; none is assumed.

Pure functions on :class:`bench.report.runs.RunData`; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.report.runs import RunData

APPROACH_FRACTION: float = 0.9
"""The approach ends when the rod has covered this fraction of the way from start to target."""

TARGET_STEP_EVENT = "target step"
"""The compliance experiment's event at which its target moves (bench.experiments.kinds.compliance)."""


@dataclass(frozen=True)
class Statement:
    """One observation of the paper, whether the samples bear it out, and the evidence."""

    text: str
    holds: bool | None
    """None when the campaign lacks the runs to decide."""
    evidence: str


def approach_time_s(run: RunData, fraction: float = APPROACH_FRACTION) -> float:
    """Seconds from the target step until the rod first covers ``fraction`` of the way to the target;
    +inf when it never does within the record."""
    t_on = run.event_time(TARGET_STEP_EVENT)
    if t_on is None:
        return math.nan
    start = float(run.params["start_mm"])
    target = float(run.params["target_mm"])
    after = run.time_s >= t_on
    covered = (run.position_mm[after] - start) / (target - start)
    reached = np.flatnonzero(covered >= fraction)
    if reached.size == 0:
        return math.inf
    return float(run.time_s[after][reached[0]] - t_on)


def approach_force_n(run: RunData, fraction: float = APPROACH_FRACTION) -> float:
    """Mean measured force during the approach (target step until ``fraction`` of the way, or the record's
    end), signed like ks (x_d - x): positive pushes the rod out."""
    t_on = run.event_time(TARGET_STEP_EVENT)
    if t_on is None:
        return math.nan
    t_end = t_on + approach_time_s(run, fraction)
    window = (run.time_s >= t_on) & (run.time_s <= t_end)
    return float(np.mean(run.force_n[window])) if np.any(window) else math.nan


def _runs(runs: Sequence[RunData], experiment: str, column: str) -> dict[float, RunData]:
    chosen = [r for r in runs if r.experiment == experiment and r.column == column and r.completed]
    return {float(r.params["ks_n_per_mm"]): r for r in sorted(chosen, key=lambda r: r.repeat, reverse=True)}


def _fmt_s(value: float) -> str:
    return "never" if math.isinf(value) else f"{value:.2f} s"


def compliance_statements(
    runs: Sequence[RunData], experiment: str | None, column: str = "experiment"
) -> list[Statement]:
    """The observations on ``experiment`` (a compliance sweep over ks), ``column`` against the simulation."""
    if experiment is None:
        return []
    measured = _runs(runs, experiment, column)
    simulated = _runs(runs, experiment, "simulation")
    out: list[Statement] = []
    if measured:
        ks = min(measured)
        text = (
            f"At the smallest ks ({ks:g} N/mm) the {column} reaches the target more slowly than the "
            "simulation"
        )
        if ks in simulated:
            t_exp, t_sim = approach_time_s(measured[ks]), approach_time_s(simulated[ks])
            holds = bool(t_exp > t_sim) if not (math.isnan(t_exp) or math.isnan(t_sim)) else None
            evidence = (
                f"{APPROACH_FRACTION:.0%} of the way in {_fmt_s(t_exp)} ({column}) against "
                f"{_fmt_s(t_sim)} (simulation)"
            )
        else:
            holds, evidence = None, "the simulation column has no run at this ks"
        out.append(Statement(text, holds, evidence))
        forces = {k: approach_force_n(r) for k, r in sorted(measured.items())}
        signs = {}
        for k, r in measured.items():
            way = float(r.params["target_mm"]) - float(r.params["start_mm"])
            signs[k] = math.copysign(1.0, way)
        pushes = [math.isfinite(f) and f * signs[k] > 0.0 for k, f in forces.items()]
        out.append(
            Statement(
                f"During the approach the force has the sign of ks (x_d - x), pushing towards the target, "
                f"at every ks ({column})",
                all(pushes) if forces else None,
                "mean force during the approach: "
                + ", ".join(f"{f:+.1f} N at ks {k:g}" for k, f in forces.items()),
            )
        )
    return out
