"""What a sweep's rows say: pass rates (overall and against each parameter), metric quantiles, the worst
cases and the Pareto front of a design trade-off. Pure: arrays in, dataclasses out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
