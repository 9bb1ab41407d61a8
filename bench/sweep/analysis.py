"""What a sweep's rows say: pass rates (overall and against each parameter), metric quantiles, the worst
cases and the Pareto front of a design trade-off. Pure: arrays in, dataclasses out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

WILSON_Z: float = 1.959963984540054
"""z of a two-sided 95 % interval: the pass rate's interval is Wilson's score interval at 95 %."""

DEFAULT_BINS: int = 5
"""Quantile bins of a numeric parameter with more than :data:`MAX_VALUES` distinct values."""

MAX_VALUES: int = 10
"""Up to this many distinct values (a grid's, a choice's), the pass rate is given per value."""

QUANTILES: tuple[float, ...] = (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclass(frozen=True, slots=True)
class Rate:
    """``passed`` of ``n``, with Wilson's 95 % interval [low, high] (NaN when n is 0)."""

    n: int
    passed: int
    rate: float
    low: float
    high: float


def pass_rate(passed: ArrayLike) -> Rate:
    """The pass rate of a boolean array (a task that did not complete has not passed)."""
    p = np.asarray(passed, dtype=bool)
    n, k = int(p.size), int(np.count_nonzero(p))
    if n == 0:
        return Rate(0, 0, math.nan, math.nan, math.nan)
    rate = k / n
    z2 = WILSON_Z**2
    centre = (rate + z2 / (2 * n)) / (1 + z2 / n)
    half = WILSON_Z * math.sqrt(rate * (1 - rate) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return Rate(n, k, rate, max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True, slots=True)
class Bin:
    """The tasks whose parameter lies in one bin (or has one value)."""

    label: str
    low: Any
    high: Any
    rate: Rate


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def pass_rate_by(
    values: Sequence[Any], passed: ArrayLike, bins: int = DEFAULT_BINS, max_values: int = MAX_VALUES
) -> list[Bin]:
    """Pass rate per value of a parameter, or per quantile bin of a numeric one with more than
    ``max_values`` distinct values (``bins`` bins of about equally many tasks; the last includes its upper
    edge)."""
    p = np.asarray(passed, dtype=bool)
    distinct = sorted(set(values), key=lambda v: (isinstance(v, str), v))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in distinct)
    if not numeric or len(distinct) <= max_values:
        return [Bin(_fmt(v), v, v, pass_rate(p[[x == v for x in values]])) for v in distinct]
    x = np.asarray(values, dtype=float)
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
    out = []
    for j in range(len(edges) - 1):
        lo, hi = float(edges[j]), float(edges[j + 1])
        last = j == len(edges) - 2
        sel = (x >= lo) & ((x <= hi) if last else (x < hi))
        out.append(Bin(f"[{lo:.4g}, {hi:.4g}{']' if last else ')'}", lo, hi, pass_rate(p[sel])))
    return out


@dataclass(frozen=True, slots=True)
class Quantiles:
    """A metric over the completed tasks: how many have a finite value, and its spread."""

    n: int
    missing: int
    """Tasks without a finite value (NaN: e.g. a step that never settles)."""
    min: float
    q: tuple[float, ...]
    """At :data:`QUANTILES`."""
    max: float


def quantiles(values: ArrayLike) -> Quantiles:
    x = np.asarray(values, dtype=float)
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return Quantiles(0, int(x.size), math.nan, tuple(math.nan for _ in QUANTILES), math.nan)
    q = tuple(float(v) for v in np.quantile(finite, QUANTILES))
    return Quantiles(int(finite.size), int(x.size - finite.size), float(finite.min()), q, float(finite.max()))


def pareto_front(objectives: ArrayLike) -> NDArray[np.intp]:
    """Indices of the rows of ``objectives`` (tasks x objectives, all to be minimised) that no other row
    dominates (no worse in every objective and better in one), among the rows with every value finite;
    sorted by the first objective."""
    y = np.asarray(objectives, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"objectives must be a 2-D array (tasks x objectives), got shape {y.shape}")
    candidates = np.nonzero(np.all(np.isfinite(y), axis=1))[0]
    front = []
    for i in candidates:
        others = y[candidates]
        dominated = np.any(np.all(others <= y[i], axis=1) & np.any(others < y[i], axis=1))
        if not dominated:
            front.append(int(i))
    return np.asarray(sorted(front, key=lambda i: tuple(y[i])), dtype=np.intp)


def severity(
    completed: ArrayLike, metrics: Sequence[ArrayLike], limits: Sequence[tuple[float | None, float | None]]
) -> NDArray[np.float64]:
    """How badly each task misses its criteria: the largest excess over a criterion's bound in units of the
    bound (0.5: 50 % over a maximum; negative: within every bound by that margin); +inf for a task that did
    not complete or has no finite value of a criterion's metric. ``metrics[j]`` holds criterion j's metric
    per task, ``limits[j]`` its (min, max)."""
    done = np.asarray(completed, dtype=bool)
    worst = np.full(done.size, -np.inf)
    for values, (lo, hi) in zip(metrics, limits, strict=True):
        v = np.asarray(values, dtype=float)
        for bound, sign in ((hi, 1.0), (lo, -1.0)):
            if bound is None:
                continue
            excess = sign * (v - bound) / max(abs(bound), np.finfo(float).tiny)
            worst = np.maximum(worst, np.where(np.isfinite(v), excess, np.inf))
    worst[~done] = np.inf
    if not metrics:
        worst[done] = 0.0
    return worst


def worst_cases(completed: ArrayLike, sev: ArrayLike, k: int) -> NDArray[np.intp]:
    """The ``k`` worst tasks: those that did not complete first, then by decreasing severity (index order
    among equals, so the choice is stable)."""
    done = np.asarray(completed, dtype=bool)
    s = np.asarray(sev, dtype=float)
    order = sorted(
        range(done.size), key=lambda i: (bool(done[i]), -s[i] if np.isfinite(s[i]) else -np.inf, i)
    )
    return np.asarray(order[:k], dtype=np.intp)


CAUSE_PASSED = "passed"
CAUSE_CALIBRATION = "valve calibration"
CAUSE_CONTROLLER = "controller: a criterion missed"
CAUSE_FAULT = "a fault latched"
CAUSE_TIMEOUT = "timeout"
CAUSE_REFUSED = "campaign refused"
CAUSE_OTHER = "other failure"
CAUSES: tuple[str, ...] = (
    CAUSE_PASSED, CAUSE_CONTROLLER, CAUSE_FAULT, CAUSE_CALIBRATION, CAUSE_TIMEOUT, CAUSE_REFUSED, CAUSE_OTHER,
)  # fmt: skip
"""Why a task did not pass, told apart: what the design is judged by (a criterion missed by runs that
completed) from what stopped the task before its runs could say anything (its valve calibration)."""
CALIBRATION_ERRORS: tuple[str, ...] = ("CalibrationError", "GeometryError", "ModelError", "BoardNotIdle")
"""The exceptions of the valve calibration (bench/calibration/errors.py, bench/workflows/calibration.py) as
a failed task's reason names them."""
FAULT_WORDS: tuple[str, ...] = ("FAULT_ACTIVE", ": no fault")


def failure_cause(
    status: str,
    reason: str,
    passed: bool,
    failed_criteria: Sequence[str],
    run_attempts: int,
    *,
    calibrates: bool,
    refused_prefix: str = "campaign refused",
) -> str:
    """Why one task did not pass (one of :data:`CAUSES`). A task whose column calibrates its valves and that
    failed before writing any run database failed in its calibration, whatever the exception."""
    if status == "completed":
        if passed:
            return CAUSE_PASSED
        if any(any(w in c for w in FAULT_WORDS) for c in failed_criteria):
            return CAUSE_FAULT
        return CAUSE_CONTROLLER
    if status == "timeout":
        return CAUSE_TIMEOUT
    if reason.startswith(refused_prefix):
        return CAUSE_REFUSED
    if reason.split(":", 1)[0] in CALIBRATION_ERRORS or (calibrates and run_attempts == 0):
        return CAUSE_CALIBRATION
    if any(w in reason for w in FAULT_WORDS):
        return CAUSE_FAULT
    return CAUSE_OTHER


@dataclass(frozen=True, slots=True)
class Influence:
    """How much one parameter moves one criterion's outcome over the sampled points.

    ``spread`` is the range of the criterion's miss rate over the parameter's bins (:func:`pass_rate_by`:
    per value, or quantile bins): 0.8 means the criterion is missed 80 % more often at one end of the
    parameter than at the other. ``rho`` is Spearman's rank correlation of the criterion's metric with a
    numeric parameter over the tasks where both are finite (NaN for a categorical parameter or too few
    tasks); a sign says which way the metric goes as the parameter grows.
    """

    parameter: str
    spread: float
    rho: float
    worst_bin: Bin
    """The bin where the criterion is missed most often (its ``rate`` is the miss rate there)."""
    best_bin: Bin


MIN_RANK_TASKS: int = 3
"""Fewer finite pairs than this give no rank correlation."""


def _ranks(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranks 0..n-1, ties given their mean rank (Spearman's convention)."""
    order = np.argsort(x, kind="stable")
    ranks = np.empty(x.size)
    ranks[order] = np.arange(x.size, dtype=float)
    for v in np.unique(x):
        tie = x == v
        if np.count_nonzero(tie) > 1:
            ranks[tie] = ranks[tie].mean()
    return ranks


def spearman(x: ArrayLike, y: ArrayLike) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` over the pairs where both are finite (NaN with fewer
    than :data:`MIN_RANK_TASKS` pairs or a constant side)."""
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(a) & np.isfinite(b)
    if np.count_nonzero(keep) < MIN_RANK_TASKS:
        return math.nan
    ra, rb = _ranks(a[keep]), _ranks(b[keep])
    if np.ptp(ra) == 0 or np.ptp(rb) == 0:
        return math.nan
    return float(np.corrcoef(ra, rb)[0, 1])


def influence(
    parameters: Mapping[str, Sequence[Any]], missed: ArrayLike, metric: ArrayLike
) -> list[Influence]:
    """The parameters ranked by their influence on one criterion, over the tasks given (the completed
    ones): by the spread of its miss rate over each parameter's bins, then by ``|rho|`` (:class:`Influence`).
    ``missed[i]`` says task i missed the criterion, ``metric[i]`` is its metric there (NaN: no value)."""
    miss = np.asarray(missed, dtype=bool)
    y = np.asarray(metric, dtype=float)
    out = []
    for name, values in parameters.items():
        if len(values) != miss.size:
            raise ValueError(f"parameter {name} has {len(values)} values for {miss.size} tasks")
        if miss.size == 0:
            continue
        bins = [b for b in pass_rate_by(values, miss) if b.rate.n]
        worst = max(bins, key=lambda b: b.rate.rate)
        best = min(bins, key=lambda b: b.rate.rate)
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        rho = spearman(np.asarray(values, dtype=float), y) if numeric else math.nan
        out.append(Influence(name, worst.rate.rate - best.rate.rate, rho, worst, best))
    return sorted(out, key=lambda f: (-f.spread, -abs(f.rho) if math.isfinite(f.rho) else 1.0, f.parameter))
