"""The physical plant with its integrator in C (``--plant-impl c``): :class:`~emulator.cplant.plant.
CPhysicalPlant`, the same interface, parameters and results as :class:`emulator.plant.physical.
PhysicalPlant` (the reference). :func:`make_plant_impl` builds a plant of either implementation."""

from __future__ import annotations

from typing import Any, Final

from emulator.plant import make_plant
from emulator.plant.base import Plant
from emulator.plant.physical_params import PhysicalParams

PLANT_IMPLS: Final = ("python", "c")
"""What integrates the physical (nonlinear) plant: the Python reference (emulator/plant/physical.py) or
the C integrator (emulator/cplant/src, compiled for the host on first use). The linear plant (eq 6 and 7)
has the Python implementation only: it is a few multiplications per sample."""

DEFAULT_PLANT_IMPL: Final = "python"


def check_plant_impl(impl: str, kind: str, params: Any) -> None:
    """Refuse (ValueError naming the problem) a plant the implementation ``impl`` cannot run."""
    if impl not in PLANT_IMPLS:
        raise ValueError(f"plant implementation must be one of {', '.join(PLANT_IMPLS)}, got {impl!r}")
    model = getattr(getattr(params, "friction", None), "model", None)
    if impl == "c" and kind == "nonlinear" and model is not None:
        from emulator.cplant.plant import FRICTION_MODELS

        if model not in FRICTION_MODELS:
            raise ValueError(
                f"the C plant has no friction model {model!r} (it has {', '.join(FRICTION_MODELS)}): "
                "run this plant with the python implementation"
            )


def make_plant_impl(kind: str, params: Any = None, seed: int | None = None, impl: str = "python") -> Plant:
    """A new plant at rest, as :func:`emulator.plant.make_plant`, the physical one integrated by ``impl``
    (:data:`PLANT_IMPLS`)."""
    check_plant_impl(impl, kind, params)
    if impl == "c" and kind == "nonlinear":
        from emulator.cplant.plant import CPhysicalPlant

        if params is not None and not isinstance(params, PhysicalParams):  # as make_plant refuses it
            raise TypeError(f"make_plant('nonlinear') needs PhysicalParams, got {type(params).__name__}")
        return CPhysicalPlant(params, seed=seed)
    return make_plant(kind, params, seed)


def prepare() -> None:
    """Build (or find in the cache) the C plant's library now; raises the build's own error."""
    from emulator.cplant.plant import plant_library

    plant_library()
