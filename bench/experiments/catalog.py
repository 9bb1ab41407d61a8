"""Every experiment kind, by the name a campaign file uses (``kind = "..."``).

The catalogue is collected from the modules of ``bench/experiments/kinds/``: each lists its
:class:`ExperimentKind` objects in a module-level ``KINDS`` tuple. A new kind is a new module there,
nothing else.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Mapping
from types import MappingProxyType

from bench.experiments import kinds as kinds_package
from bench.experiments.kind import ExperimentKind


def _collect() -> dict[str, ExperimentKind]:
    found: dict[str, ExperimentKind] = {}
    for module_info in sorted(pkgutil.iter_modules(kinds_package.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{kinds_package.__name__}.{module_info.name}")
        for kind in getattr(module, "KINDS", ()):
            if not isinstance(kind, ExperimentKind):
                raise TypeError(f"{module.__name__}.KINDS holds {kind!r}, not an ExperimentKind")
            if kind.name in found:
                raise ValueError(f"experiment kind {kind.name!r} is defined twice ({module.__name__})")
            found[kind.name] = kind
    return found


KINDS: Mapping[str, ExperimentKind] = MappingProxyType(_collect())
"""Every experiment kind, by name."""
