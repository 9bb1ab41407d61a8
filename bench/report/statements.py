"""The paper's qualitative observations on compliance control (Figures 16-17) checked as statements.

The paper reports no numbers for Figures 16 and 17; it says (section 7.2.1) that "when the value of ks is
small, position during the experiment is slightly different and rise time is slow to achieve the target
compared to the simulation ... This can be seen more clearly in Figure 17". Two statements follow, each
evaluated on the samples of the compliance experiment and reported true or false with the numbers behind
it; none is assumed:

- at the smallest ks the experiment reaches the target later than the simulation;
- Figure 17's ordering: the smaller ks, the later the rod gets there (strictly, over every ks run).

Figure 16's remark that the feedback force "gives positive force" is not a statement here: a rod that
starts at rest and moves towards a target ahead of it has a positive mean force by Newton's second law
whatever the plant, so it could never be false (docs/paper.md, Compliance).

Pure functions on :class:`bench.report.runs.RunData`; no I/O.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.report.analysis import run_stroke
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
    invalid: str = ""
    """Why the runs behind it cannot stand (an end stop, the soft limits), "" when they can."""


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


def _runs(runs: Sequence[RunData], experiment: str, column: str) -> dict[float, RunData]:
    chosen = [r for r in runs if r.experiment == experiment and r.column == column and r.completed]
    return {float(r.params["ks_n_per_mm"]): r for r in sorted(chosen, key=lambda r: r.repeat, reverse=True)}


def _fmt_s(value: float) -> str:
    return "never" if math.isinf(value) else f"{value:.2f} s"


def _invalid(runs: Sequence[RunData]) -> str:
    reasons = []
    for r in runs:
        stroke = run_stroke(r)
        if not stroke.ok:
            reasons.append(f"{r.key} {stroke.reason()}")
    return "; ".join(reasons)


def compliance_statements(
    runs: Sequence[RunData], experiment: str | None, column: str = "experiment"
) -> list[Statement]:
    """The observations on ``experiment`` (a compliance sweep over ks), ``column`` against the simulation;
    always both statements, undecided (None) where the campaign lacks the runs."""
    measured = _runs(runs, experiment, column) if experiment else {}
    simulated = _runs(runs, experiment, "simulation") if experiment else {}
    reach_text = f"At the smallest ks the {column} reaches the target more slowly than the simulation"
    order_text = f"Figure 17's ordering: the smaller ks, the later the {column} reaches the target"
    if not measured:
        why = "the campaign has no compliance experiment" if experiment is None else "no completed run"
        return [Statement(reach_text, None, why), Statement(order_text, None, why)]
    ks = min(measured)
    reach_text = (
        f"At the smallest ks ({ks:g} N/mm) the {column} reaches the target more slowly than the simulation"
    )
    if ks in simulated:
        t_exp, t_sim = approach_time_s(measured[ks]), approach_time_s(simulated[ks])
        holds = bool(t_exp > t_sim) if not (math.isnan(t_exp) or math.isnan(t_sim)) else None
        evidence = (
            f"{APPROACH_FRACTION:.0%} of the way in {_fmt_s(t_exp)} ({column}) against "
            f"{_fmt_s(t_sim)} (simulation)"
        )
        reach = Statement(reach_text, holds, evidence, _invalid([measured[ks], simulated[ks]]))
    else:
        reach = Statement(reach_text, None, "the simulation column has no run at this ks")
    times = {k: approach_time_s(r) for k, r in sorted(measured.items())}
    evidence = f"{APPROACH_FRACTION:.0%} of the way in " + ", ".join(
        f"{_fmt_s(t)} at ks {k:g}" for k, t in times.items()
    )
    if len(times) < 2:
        order = Statement(order_text, None, evidence + " (an ordering needs two ks or more)")
    elif any(math.isnan(t) for t in times.values()):
        order = Statement(order_text, None, evidence + " (a run without its target step event)")
    else:
        ordered = [times[k] for k in sorted(times)]  # ascending ks: each must be strictly faster
        holds = all(a > b for a, b in itertools.pairwise(ordered))
        order = Statement(order_text, holds, evidence, _invalid(list(measured.values())))
    return [reach, order]
