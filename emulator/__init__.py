"""The emulated PSoC board: firmware loop, I2C bus, pneumatic plant, pty and TCP endpoints.

The public surface a host program may rely on (the bench's launcher starts ``python -m emulator``): the
command line, the plant kinds and firmwares it accepts, and the check its ``--plant-params`` file goes
through, so that a host can refuse a parameter set before it starts anything.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from emulator.firmwares import FIRMWARES
from emulator.plant.factory import KINDS as PLANT_KINDS


def check_plant_params(kind: str, overrides: Mapping[str, Any]) -> None:
    """Validate plant parameter overrides (a ``--plant-params`` file's tables, without ``kind``) exactly as
    the emulator will when it starts; raises ``ValueError`` (``InvalidParameterError``, its ``name`` the
    dotted parameter) when it would refuse them."""
    from emulator.plant.params import params_from_mapping

    params_from_mapping({**overrides, "kind": kind})


def plant_param_defaults(kind: str) -> dict[str, Any]:
    """The default parameter set of plant ``kind`` as the tables of a ``--plant-params`` file."""
    from emulator.plant.params import params_from_mapping, params_to_mapping

    mapping = params_to_mapping(params_from_mapping({"kind": kind}))
    mapping.pop("kind")
    return mapping


__all__ = ["FIRMWARES", "PLANT_KINDS", "check_plant_params", "plant_param_defaults"]
