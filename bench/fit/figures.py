"""A fit's figures: one measured value against its target and tolerance, and the penalty it adds to the loss.

Each figure says how it is compared (``how``):

- ``"relative"``: within ``tolerance`` of the target as a ratio, penalty (ln(value / target) / ln(1 +
  tolerance))^2, so 1 at the tolerance's edge either way (too fast misses as much as too slow);
- ``"absolute"``: |value - target| <= tolerance, penalty ((value - target) / tolerance)^2;
- ``"at_most"`` / ``"at_least"``: one-sided, penalty ((excess) / tolerance)^2 beyond the bound, 0 inside;
- ``"true"``: a statement (value 1 true, 0 false), penalty 0 or 1.

A value that could not be measured (NaN: the run failed, the step never rose) or is infinite (never
settled) costs :data:`MISSING_PENALTY`, as much as a figure 10 tolerances off. A figure's ``role`` is
``"fit"`` (the loss sums these), ``"held_out"`` (measured on the fitted plant, not fitted: it says whether the
fit generalises) or ``"report"`` (shown beside the others, e.g. a figure the loss reads in another form).

:attr:`Figure.within` is the verdict as the paper's targets state it (within the tolerance as a ratio
|value / target - 1| <= tolerance, or the bound met), not the penalty's shape.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

MISSING_PENALTY: float = 100.0
"""Penalty of a figure that could not be measured or never happened (10 tolerances off, squared)."""


@dataclass(frozen=True)
class Figure:
    """One figure of a fit (see the module docstring)."""

    name: str
    value: float
    target: float
    tolerance: float
    how: str
    role: str = "fit"
    unit: str = ""

    def penalty(self) -> float:
        v = self.value
        if v is None or not math.isfinite(v):
            return MISSING_PENALTY
        if self.how == "relative":
            if v <= 0.0:
                return MISSING_PENALTY
            return (math.log(v / self.target) / math.log1p(self.tolerance)) ** 2
        if self.how == "absolute":
            return ((v - self.target) / self.tolerance) ** 2
        if self.how == "at_most":
            return (max(0.0, v - self.target) / self.tolerance) ** 2
        if self.how == "at_least":
            return (max(0.0, self.target - v) / self.tolerance) ** 2
        if self.how == "true":
            return 0.0 if v >= 0.5 else 1.0
        raise ValueError(f"figure {self.name}: unknown comparison {self.how!r}")

    @property
    def within(self) -> bool:
        """Whether the figure meets its target as stated (module docstring): green."""
        v = self.value
        if v is None or not math.isfinite(v):
            return False
        if self.how == "relative":
            return abs(v / self.target - 1.0) <= self.tolerance + 1e-12
        if self.how == "absolute":
            return abs(v - self.target) <= self.tolerance + 1e-12
        if self.how == "at_most":
            return v <= self.target
        if self.how == "at_least":
            return v >= self.target
        return v >= 0.5

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["penalty"] = self.penalty()
        out["within"] = self.within
        for key in ("value", "target"):
            if isinstance(out[key], float) and not math.isfinite(out[key]):
                out[key] = str(out[key])
        return out


def loss(figures: list[Figure]) -> float:
    """The fit's loss: the sum of the penalties of the figures whose role is ``"fit"``."""
    return float(sum(f.penalty() for f in figures if f.role == "fit"))
