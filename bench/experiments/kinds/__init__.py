"""The experiment kinds, one module each, and :data:`KINDS`, every kind by the name a campaign file uses
(``kind = "..."``).

Each module lists its :class:`ExperimentKind` objects in a module-level ``KINDS`` tuple; the catalogue is
collected from them here, so a new kind is a new module in this folder, nothing else. The catalogue lives
in the kinds' own package (not beside ``bench/experiments/kind.py``), so that the kinds import the
experiments' parts and nothing there imports the kinds: no circle between the two packages.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Mapping
from types import MappingProxyType

from bench.experiments.kind import ExperimentKind


def _collect() -> dict[str, ExperimentKind]:
    found: dict[str, ExperimentKind] = {}
    for module_info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{module_info.name}")
        for kind in getattr(module, "KINDS", ()):
            if not isinstance(kind, ExperimentKind):
                raise TypeError(f"{module.__name__}.KINDS holds {kind!r}, not an ExperimentKind")
            if kind.name in found:
                raise ValueError(f"experiment kind {kind.name!r} is defined twice ({module.__name__})")
            found[kind.name] = kind
    return found


KINDS: Mapping[str, ExperimentKind] = MappingProxyType(_collect())
"""Every experiment kind, by name."""
