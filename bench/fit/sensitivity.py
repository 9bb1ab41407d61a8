"""Which parameters a response depends on, from sampled points: a sensitivity ranking.

Pure: points (parameter values) and their responses in, a ranking out. It works on any set of points: a
sweep's random, Latin hypercube or Sobol points (``bench/sweep``), or the points a fit samples around its
result. For each parameter, the points are cut into :data:`BINS` equal-count bins along it and the mean
response of each bin is taken (the response as a function of that parameter alone, the others averaged
over): the parameter's

- ``effect``: the spread (largest minus smallest) of its step function, in the response's unit;
- ``share``: the part of the response's variance its step function explains (a first-order sensitivity
  index; it sees effects that are not monotonic, as near a fit's optimum).

The ranking orders by ``effect``. A parameter is ``determined`` by the data when its effect reaches
``threshold``: a fit's loss rises by at least that much when the parameter alone moves across the sampled
range (for a fit's local sample, a change of its value by the box's relative half-width either way).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

BINS: int = 4
"""Bins along each parameter (equal counts of points)."""

BACKFIT_ROUNDS: int = 5
"""Rounds of backfitting of the additive model (module docstring)."""


@dataclass(frozen=True)
class Sensitivity:
    """One parameter's place in the ranking (module docstring)."""

    name: str
    effect: float
    share: float
    determined: bool

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "effect": self.effect, "share": self.share, "determined": self.determined}


def _numeric(values: Sequence[object]) -> np.ndarray:
    """Values as numbers: a choice's options by their order of first appearance."""
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        order: dict[object, int] = {}
        return np.asarray([order.setdefault(v, len(order)) for v in values], dtype=float)


def rank(
    points: Sequence[Mapping[str, object]],
    responses: Sequence[float],
    *,
    threshold: float = 1.0,
    bins: int = BINS,
) -> list[Sensitivity]:
    """The ranking of every parameter the points vary, most effective first (module docstring). Points whose
    response is not finite are left out."""
    y = np.asarray(responses, dtype=float)
    keep = np.isfinite(y)
    pts = [p for p, k in zip(points, keep, strict=True) if k]
    y = y[keep]
    if len(pts) < 2 * bins:
        raise ValueError(f"{len(pts)} points with a finite response: a ranking needs at least {2 * bins}")
    names = [n for n in pts[0] if len({repr(p[n]) for p in pts}) > 1]
    total = float(np.var(y))
    groups = {}
    for name in names:
        x = _numeric([p[name] for p in pts])
        order = np.argsort(x, kind="stable")
        groups[name] = [g for g in np.array_split(order, min(bins, len({*x}))) if g.size]
    # an additive model by backfitting: each parameter's bin means of what the others leave unexplained,
    # so a strong parameter's effect does not show up as noise in a weak one's bins
    effects = {name: np.zeros(y.size) for name in names}
    mean = float(y.mean())
    for _ in range(BACKFIT_ROUNDS):
        for name in names:
            rest = y - mean - sum(effects[n] for n in names if n != name)
            f = np.zeros(y.size)
            for g in groups[name]:
                f[g] = rest[g].mean()
            effects[name] = f - f.mean()
    out = []
    for name in names:
        means = np.array([effects[name][g[0]] for g in groups[name]])
        effect = float(means.max() - means.min())
        share = float(np.var(effects[name])) / total if total > 0.0 else 0.0
        out.append(Sensitivity(name, effect, share, effect >= threshold))
    out.sort(key=lambda s: (-s.effect, s.name))
    return out


def local_box(
    center: Mapping[str, object],
    relative: float,
    n: int,
    seed: int,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> list[dict[str, object]]:
    """``n`` Latin hypercube points in the box of +-``relative`` (as a fraction of each value) around
    ``center``'s numeric parameters (a value of 0 moves by ``relative`` in absolute terms), each kept within
    its ``bounds`` where given."""
    from scipy.stats import qmc

    names = [k for k, v in center.items() if isinstance(v, int | float) and not isinstance(v, bool)]
    values = {k: float(center[k]) for k in names}  # type: ignore[arg-type]
    unit = qmc.LatinHypercube(d=len(names), seed=seed).random(n)
    points = []
    for row in unit:
        point = dict(center)
        for name, u in zip(names, row, strict=True):
            value = values[name]
            span = abs(value) * relative if value != 0.0 else relative
            moved = value + (2.0 * u - 1.0) * span
            if bounds and name in bounds:
                moved = min(bounds[name][1], max(bounds[name][0], moved))
            point[name] = moved
        points.append(point)
    return points
