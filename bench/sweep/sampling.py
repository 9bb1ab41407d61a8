"""The points of a sweep: a full grid, or random, Latin hypercube or Sobol points (``scipy.stats.qmc``) in the
unit hypercube mapped through each parameter's distribution; and the tasks' seeds.

Pure: distributions and seeds in, values out; the same seed gives the same points and seeds on any machine.
Seeds come from one ``numpy.random.SeedSequence(seed)``: its first child draws the points, its second is
spawned once per task, so the points and the tasks' seeds are independent streams and a task's seed does
not depend on how many parameters are varied.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

SAMPLERS: tuple[str, ...] = ("grid", "random", "lhs", "sobol")
"""``grid``: every combination of each parameter's grid values; ``random``: independent uniform points;
``lhs``: a Latin hypercube (each parameter's range cut into n equal strata, one point in each);
``sobol``: a scrambled Sobol sequence (balanced for a power of 2 points)."""

DISTRIBUTIONS: tuple[str, ...] = ("uniform", "loguniform", "normal", "integer", "choice")
"""``uniform`` and ``loguniform`` on [low, high]; ``normal``: mean and std, truncated to [low, high] (a
physical parameter has bounds); ``integer``: every whole number in low..high alike; ``choice``: the listed
values alike."""

NUMERIC_DISTRIBUTIONS: tuple[str, ...] = ("uniform", "loguniform", "normal")
"""Continuous distributions, whose values are floats."""


@dataclass(frozen=True, slots=True)
class Distribution:
    """How one parameter is drawn. Fields not used by ``kind`` are None (or empty); :mod:`bench.sweep.spec`
    validates them, this class only computes."""

    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple[Any, ...] = ()
    """The values of a ``choice``."""
    levels: int | None = None
    """Grid points of a ``uniform`` (evenly spaced) or ``loguniform`` (geometrically spaced) parameter."""

    @property
    def dtype(self) -> str:
        """``"float"``, ``"int"``, ``"str"`` or ``"bool"``: the type of every value drawn."""
        if self.kind in NUMERIC_DISTRIBUTIONS:
            return "float"
        if self.kind == "integer":
            return "int"
        types = {type(v) for v in self.values}
        if types == {bool}:
            return "bool"
        if types == {str}:
            return "str"
        return "int" if types == {int} else "float"

    def grid(self) -> tuple[Any, ...]:
        """The values a grid sweeps (``levels`` points for uniform and loguniform); ValueError: normal."""
        if self.kind == "choice":
            return tuple(self._typed(v) for v in self.values)
        assert self.low is not None and self.high is not None
        if self.kind == "integer":
            return tuple(range(int(self.low), int(self.high) + 1))
        if self.kind == "normal" or self.levels is None:
            raise ValueError(f"a {self.kind} parameter has no grid values without levels")
        if self.kind == "uniform":
            points = np.linspace(self.low, self.high, self.levels)
        else:
            points = np.geomspace(self.low, self.high, self.levels)
        return tuple(float(x) for x in points)

    def from_unit(self, u: NDArray[np.float64]) -> tuple[Any, ...]:
        """The values at the unit-interval points ``u`` (the inverse of the distribution function)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if self.kind == "choice":
            k = len(self.values)
            idx = np.minimum((u * k).astype(int), k - 1)
            return tuple(self._typed(self.values[i]) for i in idx)
        assert self.low is not None and self.high is not None
        lo, hi = self.low, self.high
        if self.kind == "integer":
            count = int(hi) - int(lo) + 1
            return tuple(int(lo) + int(min(math.floor(x * count), count - 1)) for x in u)
        if self.kind == "uniform":
            x = lo + u * (hi - lo)
        elif self.kind == "loguniform":
            x = np.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        elif self.kind == "normal":
            from scipy.stats import truncnorm

            assert self.mean is not None and self.std is not None
            a, b = (lo - self.mean) / self.std, (hi - self.mean) / self.std
            x = truncnorm.ppf(u, a, b, loc=self.mean, scale=self.std)
        else:
            raise ValueError(f"unknown distribution {self.kind!r}")
        # the inverse distribution functions reach the bounds only up to rounding
        return tuple(float(v) for v in np.clip(x, lo, hi))

    def _typed(self, value: Any) -> Any:
        kind = self.dtype
        if kind == "float":
            return float(value)
        if kind == "int":
            return int(value)
        return value


@dataclass(frozen=True, slots=True)
class Design:
    """The sweep's points: ``values[i][j]`` is parameter j at point i."""

    values: tuple[tuple[Any, ...], ...]
    unit: NDArray[np.float64] | None
    """The points in the unit hypercube, shape (points, parameters); None for a grid."""

    def __len__(self) -> int:
        return len(self.values)


def streams(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """(points, tasks): the two independent seed streams of a sweep seeded with ``seed``."""
    points, tasks = np.random.SeedSequence(seed).spawn(2)
    return points, tasks


def task_seeds(seed: int, n: int) -> tuple[int, ...]:
    """One 32-bit seed per task, from ``SeedSequence(seed)``'s task stream spawned ``n`` times (task i's seed
    does not depend on n)."""
    _, tasks = streams(seed)
    return tuple(int(child.generate_state(1, dtype=np.uint32)[0]) for child in tasks.spawn(n))


def grid_size(distributions: Sequence[Distribution]) -> int:
    """Points of the full grid over ``distributions``."""
    return math.prod(len(d.grid()) for d in distributions)


def _qmc(name: str, d: int, rng: np.random.Generator) -> Any:
    from scipy.stats import qmc

    engine = qmc.LatinHypercube if name == "lhs" else qmc.Sobol
    try:
        return engine(d, rng=rng)
    except TypeError:  # scipy < 1.15 names the generator ``seed``
        return engine(d, seed=rng)


def unit_points(sampler: str, n: int, d: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` points in the unit hypercube of dimension ``d`` (not for ``grid``)."""
    if sampler == "random":
        return rng.random((n, d))
    if sampler in ("lhs", "sobol"):
        return np.asarray(_qmc(sampler, d, rng).random(n), dtype=float)
    raise ValueError(f"sampler {sampler!r} has no unit points (one of {', '.join(SAMPLERS[1:])})")


def draw(distributions: Sequence[Distribution], sampler: str, n: int, seed: int) -> Design:
    """The sweep's points: the full grid (``n`` ignored), or ``n`` points of ``sampler`` from the points
    stream of ``seed`` (:func:`streams`)."""
    if not distributions:
        raise ValueError("a sweep varies at least one parameter")
    if sampler == "grid":
        grids = [d.grid() for d in distributions]
        return Design(tuple(itertools.product(*grids)), None)
    points_seed, _ = streams(seed)
    u = unit_points(sampler, n, len(distributions), np.random.default_rng(points_seed))
    columns = [d.from_unit(u[:, j]) for j, d in enumerate(distributions)]
    return Design(tuple(zip(*columns, strict=True)), u)


def budget_indices(points: int, max_tasks: int | None) -> tuple[int, ...]:
    """The points a sweep run on a budget of ``max_tasks`` tasks runs: all of them without a budget or when
    it covers them; else that many, evenly spread over the point numbers from the first to the last (a
    grid's corners and a Latin hypercube's points alike keep their own values and seeds)."""
    if max_tasks is None or max_tasks >= points:
        return tuple(range(points))
    if max_tasks < 1:
        raise ValueError(f"a budget of at least one task, got {max_tasks}")
    if max_tasks == 1:
        return (0,)
    step = (points - 1) / (max_tasks - 1)
    return tuple(sorted({round(k * step) for k in range(max_tasks)}))
