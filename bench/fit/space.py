"""The search space of a plant fit: which parameters move, within which limits, on which scale.

A fit moves parameters of the physical plant within their documented physical ranges (the emulator's
:func:`emulator.plant_param_ranges`, docs/plant.md) and keeps every other parameter where a base parameter
set has it (the default plant, or a file). The optimiser works on the unit cube: coordinate u in [0, 1]
maps to a value linearly, logarithmically (conductances, known to an order of magnitude) or, for a choice
such as the valve arrangement, to one of its options. Two couplings keep a candidate physical: the Coulomb
friction is at most the static friction (a candidate above is set to it), and a supply line with a volume
has a restriction (the ranges keep every line conductance above 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from emulator import plant_param_ranges, valve_layouts


@dataclass(frozen=True)
class Dimension:
    """One moved parameter: dotted ``name`` (``valves.c_supply_1_dm3_s_bar``), limits and scale
    (``"linear"``, ``"log"``, or ``"choice"`` among ``choices``)."""

    name: str
    low: float = 0.0
    high: float = 1.0
    scale: str = "linear"
    choices: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        if self.scale == "choice":
            if not self.choices:
                raise ValueError(f"{self.name}: a choice needs its options")
            return
        if self.scale not in ("linear", "log"):
            raise ValueError(f"{self.name}: scale must be linear, log or choice, got {self.scale!r}")
        if not self.low < self.high:
            raise ValueError(f"{self.name}: low {self.low} must be below high {self.high}")
        if self.scale == "log" and self.low <= 0.0:
            raise ValueError(f"{self.name}: a log scale needs low > 0, got {self.low}")

    def value(self, u: float) -> Any:
        """The parameter value at unit coordinate ``u``."""
        u = min(1.0, max(0.0, float(u)))
        if self.scale == "choice":
            return self.choices[min(len(self.choices) - 1, int(u * len(self.choices)))]
        if self.scale == "log":
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)

    def unit(self, value: Any) -> float:
        """The unit coordinate of ``value`` (clipped into the range; a choice's middle of its slot). A
        restriction's conductance of 0 means none (emulator/plant/physical_params.py, SupplyParams): on a
        log scale it maps to the range's high end, the least restricting value the search knows."""
        if self.scale == "choice":
            return (self.choices.index(value) + 0.5) / len(self.choices)
        if self.scale == "log" and float(value) <= 0.0:
            return 1.0
        v = min(self.high, max(self.low, float(value)))
        if self.scale == "log":
            return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (v - self.low) / (self.high - self.low)


def physical_dimensions(
    names: Sequence[str] | None = None,
    *,
    layouts: Sequence[str] | None = None,
    narrow: Mapping[str, tuple[float, float]] | None = None,
) -> list[Dimension]:
    """The documented physical ranges as dimensions (all of them, or those ``names``), and the valve
    arrangement as a choice among ``layouts`` (None: every arrangement; an empty list: not moved).
    ``narrow`` replaces some ranges by narrower ones (what a user knows of the rig); each must lie within
    the documented range (ValueError)."""
    ranges = {r.name: r for r in plant_param_ranges()}
    for name, (low, high) in (narrow or {}).items():
        if name not in ranges:
            raise ValueError(f"--range {name}: no documented range for it")
        r = ranges[name]
        if not r.low <= low < high <= r.high:
            raise ValueError(
                f"--range {name}={low:g}:{high:g} must lie within its physical range {r.low:g}..{r.high:g}"
            )
        ranges[name] = type(r)(r.name, low, high, r.scale, f"narrowed from {r.low:g}..{r.high:g}: {r.source}")
    chosen = list(ranges) if names is None else list(names)
    unknown = [n for n in chosen if n not in ranges and n != "valves.layout"]
    if unknown:
        raise KeyError(f"no documented range for {', '.join(unknown)} (known: {', '.join(ranges)})")
    dims = [
        Dimension(n, ranges[n].low, ranges[n].high, ranges[n].scale, source=ranges[n].source)
        for n in chosen
        if n != "valves.layout"
    ]
    options = tuple(valve_layouts()) if layouts is None else tuple(layouts)
    if (names is None or "valves.layout" in chosen) and len(options) > 1:
        dims.append(
            Dimension("valves.layout", scale="choice", choices=options, source="docs/plant.md, Valves")
        )
    return dims


def _set(tree: dict[str, Any], dotted: str, value: Any) -> None:
    section, key = dotted.split(".", 1)
    tree.setdefault(section, {})[key] = value


def _get(tree: Mapping[str, Any], dotted: str) -> Any:
    section, key = dotted.split(".", 1)
    return tree.get(section, {}).get(key)


@dataclass(frozen=True)
class Space:
    """The moved ``dimensions`` over the ``base`` parameter tables (a ``--plant-params`` file's layout,
    without ``kind``; the emulator's defaults fill what it does not state)."""

    dimensions: tuple[Dimension, ...]
    base: Mapping[str, Any]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dimensions)

    def overrides(self, x: Sequence[float]) -> dict[str, Any]:
        """The parameter tables of the candidate at unit coordinates ``x``: the base with each moved
        parameter set (module docstring: the couplings applied)."""
        if len(x) != len(self.dimensions):
            raise ValueError(f"{len(x)} coordinates for {len(self.dimensions)} dimensions")
        tree: dict[str, Any] = {k: dict(v) for k, v in self.base.items()}
        for dim, u in zip(self.dimensions, x, strict=True):
            _set(tree, dim.name, dim.value(u))
        static, coulomb = _get(tree, "friction.static_n"), _get(tree, "friction.coulomb_n")
        if static is not None and coulomb is not None and coulomb > static:
            _set(tree, "friction.coulomb_n", static)
        return tree

    def values(self, x: Sequence[float]) -> dict[str, Any]:
        """Each moved parameter's value at ``x`` as the plant gets it (dotted name -> value; the couplings
        of :meth:`overrides` applied)."""
        tree = self.overrides(x)
        return {d.name: _get(tree, d.name) for d in self.dimensions}

    def unit_of(self, tables: Mapping[str, Any], defaults: Mapping[str, Any]) -> list[float]:
        """The unit coordinates of the parameter set ``tables`` (``defaults`` for what it does not state)."""
        out = []
        for dim in self.dimensions:
            value = _get(tables, dim.name)
            out.append(dim.unit(_get(defaults, dim.name) if value is None else value))
        return out
