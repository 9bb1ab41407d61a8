"""Plant models of the pneumatic actuator: the physical (nonlinear) cylinder and the paper's eq 6/7.

Public API: :class:`Plant` (the interface) and :class:`Mounting`, :func:`make_plant`, :func:`load_params` /
:func:`save_params`, the parameter dataclasses, and the eq (40) sensor helpers
:func:`force_n_to_count` / :func:`count_to_force_n`.
"""

from __future__ import annotations

from emulator.plant.base import Mounting, Plant, PlantKind
from emulator.plant.factory import make_plant
from emulator.plant.params import ArxParams, LinearParams, load_params, save_params
from emulator.plant.sensors import SensorParams, count_to_force_n, force_n_to_count
from emulator.plant.validation import InvalidParameterError

__all__ = [
    "ArxParams",
    "InvalidParameterError",
    "LinearParams",
    "Mounting",
    "Plant",
    "PlantKind",
    "SensorParams",
    "count_to_force_n",
    "force_n_to_count",
    "load_params",
    "make_plant",
    "save_params",
]
