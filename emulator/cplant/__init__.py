"""The physical plant with its integrator in C (``--plant-impl c``): :class:`CPhysicalPlant`, the same
interface, parameters and results as :class:`emulator.plant.physical.PhysicalPlant` (the reference)."""

from __future__ import annotations
