"""Named plant parameter sets shipped with the emulator.

A preset is a parameter file kept beside this module. ``viscous_main_62b62a1`` is the overdamped plant
that was the default before the physical one (docs/plant.md, "Presets"): tests of a mechanism tuned on it
(a firmware rule, an identification workflow) pin it, so that they keep testing the mechanism rather than
how close the default plant comes to the paper.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from emulator.plant.params import load_params

DEFAULT = "ideal_valves_and_supply"
"""The preset the default plant's values are (``PhysicalParams()``; tests/plant/test_plant_docs.py holds the
two equal). ``scripts/plant_defaults.py FILE`` makes a fit's plant file the default: it writes the values
into the parameter dataclasses, the file to the ``paper_fit`` preset and this name to ``paper_fit``."""

PREVIOUS_DEFAULT = "viscous_main_62b62a1"
"""The default plant of main 62b62a1: fast valves, viscous friction 700 N s/m, a 0.18 s force-sensor lag."""


def preset_names() -> tuple[str, ...]:
    """The presets shipped, by name."""
    return tuple(sorted(p.stem for p in Path(__file__).parent.glob("*.toml")))


def preset_path(name: str) -> Path:
    """The file of preset ``name``; ``KeyError`` naming the presets there are if there is none."""
    path = Path(__file__).parent / f"{name}.toml"
    if not path.is_file():
        raise KeyError(f"no plant preset {name!r}; presets: {', '.join(preset_names())}")
    return path


def load_preset(name: str) -> Any:
    """The parameters of preset ``name``, as :func:`emulator.plant.load_params` reads them."""
    return load_params(preset_path(name))
