"""``make_plant``: build a plant of either kind from its parameter set."""

from __future__ import annotations

from typing import Any

from emulator.plant.base import Plant
from emulator.plant.params import LinearParams
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.validation import one_of

KINDS = ("nonlinear", "linear")


def make_plant(kind: str = "nonlinear", params: Any = None, seed: int | None = None) -> Plant:
    """A new plant at rest: ``"nonlinear"`` (the physical cylinder) or ``"linear"`` (eq 6 and 7).

    ``params`` is the kind's parameter set (:class:`~emulator.plant.params.LinearParams` or
    :class:`~emulator.plant.physical_params.PhysicalParams`; ``None`` = the calibrated default) and
    ``seed`` seeds the sensor noise (same seed, same input: identical output).
    """
    one_of("kind", kind, KINDS)
    if kind == "linear":
        from emulator.plant.linear import LinearPlant

        if params is not None and not isinstance(params, LinearParams):
            raise TypeError(f"make_plant('linear') needs LinearParams, got {type(params).__name__}")
        return LinearPlant(params, seed=seed)
    from emulator.plant.physical import PhysicalPlant

    if params is not None and not isinstance(params, PhysicalParams):
        raise TypeError(f"make_plant('nonlinear') needs PhysicalParams, got {type(params).__name__}")
    return PhysicalPlant(params, seed=seed)
