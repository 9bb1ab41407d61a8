"""Plant parameter sets: typed, validated, with units and the source of every default value.

Two kinds: :class:`LinearParams` (the paper's identified ARX models, eq 6 and 7) and
:class:`PhysicalParams` (the nonlinear double-acting cylinder). Both load from and save to TOML or
JSON with a top-level ``kind = "linear"`` or ``kind = "nonlinear"`` (:func:`load_params`,
:func:`save_params`). Invalid values raise :class:`~emulator.plant.validation.InvalidParameterError`
naming the parameter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from emulator.plant import validation as v
from emulator.plant.base import MOUNTING_NAMES
from emulator.plant.params_io import from_mapping, read_mapping, to_mapping, write_mapping
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.sensors import SensorParams
from protocol.constants import TICK_PERIOD_S

__all__ = [
    "PAPER_FORCE_ARX",
    "PAPER_POSITION_ARX",
    "ArxParams",
    "LinearParams",
    "PhysicalParams",
    "SensorParams",
    "load_params",
    "params_from_mapping",
    "params_to_mapping",
    "save_params",
]

ARX_MAX_ORDER = 3
"""The linear plant runs ARX models up to [na nb] = [3 3] with delay nk = 1 (eq 1 with d = 1)."""


@dataclass(frozen=True)
class ArxParams:
    """One ARX model with delay nk = 1 (eq 1): A(z^-1) y = B(z^-1) u.

    A(z^-1) = 1 + a[0] z^-1 + a[1] z^-2 + a[2] z^-3, B(z^-1) = b[0] z^-1 + b[1] z^-2 + b[2] z^-3
    (shorter lists are padded with zeros). u is the PWM duty in counts.
    """

    a: tuple[float, ...] = (0.0,)
    b: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        v.coefficients("a", self.a, ARX_MAX_ORDER)
        v.coefficients("b", self.b, ARX_MAX_ORDER)

    def padded(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(a1, a2, a3), (b1, b2, b3), zero-padded to order 3."""
        a = (*self.a, 0.0, 0.0, 0.0)[:ARX_MAX_ORDER]
        b = (*self.b, 0.0, 0.0, 0.0)[:ARX_MAX_ORDER]
        return (a[0], a[1], a[2]), (b[0], b[1], b[2])


PAPER_POSITION_ARX = ArxParams(a=(-1.932, 1.09, -0.1577), b=(0.001269, 0.0004517, -0.0003498))
"""Eq (6): the paper's position model, mm per PWM count, identified with a square wave, rod free."""

PAPER_FORCE_ARX = ArxParams(a=(-0.6513, -0.2287, -0.05708), b=(0.04097, 0.04577, 0.01379))
"""Eq (7): the paper's force model, N per PWM count, identified with a PRBS, rod held."""


@dataclass(frozen=True)
class LinearParams:
    """The linear plant: eq (6) for position (mm) and eq (7) for force (N), driven by the same PWM."""

    KIND: ClassVar[str] = "linear"
    position: ArxParams = PAPER_POSITION_ARX
    """Position model, mm per PWM count (default eq 6)."""
    force: ArxParams = PAPER_FORCE_ARX
    """Force model, N per PWM count (default eq 7)."""
    initial_position_mm: float = 100.0
    """Position at which the plant starts at rest (eq 6 runs on the deviation from it)."""
    ts_s: float = TICK_PERIOD_S
    """Sample time of the models (the paper's Ts = 0.01 s)."""
    mounting: str = "horizontal"
    """How the modelled cylinder is mounted (``mechanics.mounting`` of the physical plant's names). The
    linear models have no gravity; the plant only reports it, as the fixture's MOUNTING register does."""
    sensors: SensorParams = field(default_factory=SensorParams)

    def __post_init__(self) -> None:
        for name in ("position", "force"):
            if not isinstance(getattr(self, name), ArxParams):
                raise v.InvalidParameterError(name, "must be an ArxParams")
        v.finite("initial_position_mm", self.initial_position_mm)
        v.positive("ts_s", self.ts_s)
        v.one_of("mounting", self.mounting, list(MOUNTING_NAMES))


def _kind_class(kind: str) -> type:
    classes: dict[str, type] = {LinearParams.KIND: LinearParams, PhysicalParams.KIND: PhysicalParams}
    v.one_of("kind", kind, list(classes))
    return classes[kind]


def params_from_mapping(data: dict[str, Any]) -> Any:
    """A parameter set from a mapping holding ``kind`` ("linear" or "nonlinear") and its sections."""
    data = dict(data)
    kind = data.pop("kind", None)
    if not isinstance(kind, str):
        raise v.InvalidParameterError("kind", f'must be "linear" or "nonlinear", got {kind!r}')
    return from_mapping(_kind_class(kind), data)


def params_to_mapping(params: Any) -> dict[str, Any]:
    """The mapping (with ``kind`` first) that :func:`params_from_mapping` reads back to ``params``."""
    return {"kind": params.KIND, **to_mapping(params)}


def load_params(path: str | Path) -> Any:
    """Load a :class:`LinearParams` or :class:`PhysicalParams` from a ``.toml`` or ``.json`` file."""
    return params_from_mapping(read_mapping(path))


def save_params(path: str | Path, params: Any) -> None:
    """Save a parameter set to a ``.toml`` or ``.json`` file that :func:`load_params` reads back."""
    write_mapping(path, params_to_mapping(params))
