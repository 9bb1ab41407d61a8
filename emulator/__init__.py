"""The emulated PSoC board: firmware loop, I2C bus, pneumatic plant, pty, TCP and RFC 2217
endpoints.

The public surface a host program may rely on (the bench's launcher starts ``python -m emulator``): the
command line, the plant kinds and firmwares it accepts (and the environment variable that chooses the
firmware of every emulator a program starts), and the check its ``--plant-params`` file goes through, so
that a host can refuse a parameter set before it starts anything; for a host that evaluates plants in
process (the bench's plant fit, docs/architecture.md), the replay API (:mod:`emulator.replay`: one board on
one plant, writes in, samples out) and the documented physical ranges of the plant's parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from emulator.plant.factory import KINDS as PLANT_KINDS
from emulator.plant.params import params_from_mapping, params_to_mapping
from emulator.plant.params_io import dumps_toml, write_mapping
from emulator.plant.physical_params import VALVE_LAYOUTS

FIRMWARE_ENV = "PNEUMO_EMULATOR_FIRMWARE"
"""Environment variable giving the emulator's default firmware (``--firmware`` overrides it), so that a
program that starts emulators (the bench's campaign runner, a sweep's workers) chooses their firmware
without a flag of its own."""


PLANT_IMPL_ENV = "PNEUMO_EMULATOR_PLANT_IMPL"
"""Environment variable giving the emulator's default plant implementation (``--plant-impl`` overrides
it), as :data:`FIRMWARE_ENV` gives its firmware."""


def plant_impls() -> tuple[str, ...]:
    """The plant implementations ``--plant-impl`` accepts (emulator.cplant.PLANT_IMPLS)."""
    from emulator.cplant import PLANT_IMPLS

    return tuple(PLANT_IMPLS)


def prepare_plant_impl(impl: str) -> None:
    """Build what ``--plant-impl`` needs now (the C plant's library, cached per source hash), once for every
    emulator started afterwards; raises the build's own error (``CompilerMissing``, ``BuildFailed``)."""
    if impl == "c":
        from emulator.cplant import prepare

        prepare()


def firmwares() -> tuple[str, ...]:
    """The firmwares ``--firmware`` accepts (emulator.assembly.FIRMWARES)."""
    from emulator.assembly import FIRMWARES

    return tuple(FIRMWARES)


def prepare_firmware(firmware: str) -> None:
    """Build what ``--firmware`` needs now, once for every emulator started afterwards (the C library, or
    the AVR image and its simavr harness; cached per source hash), so that a program starting many
    emulators does not see the first one spend its start-up compiling. Raises the build's own error
    (``CompilerMissing``, ``BuildFailed``) when it cannot."""
    if firmware == "c":
        from emulator.cfirmware.build import build_shared_library

        build_shared_library()
    elif firmware == "avr":
        from emulator.cfirmware.avr import prepare

        prepare()


def check_plant_params(kind: str, overrides: Mapping[str, Any]) -> None:
    """Validate plant parameter overrides (a ``--plant-params`` file's tables, without ``kind``) exactly as
    the emulator will when it starts; raises ``ValueError`` (``InvalidParameterError``, its ``name`` the
    dotted parameter) when it would refuse them."""

    params_from_mapping({**overrides, "kind": kind})


def plant_param_defaults(kind: str) -> dict[str, Any]:
    """The default parameter set of plant ``kind`` as the tables of a ``--plant-params`` file."""

    mapping = params_to_mapping(params_from_mapping({"kind": kind}))
    mapping.pop("kind")
    return mapping


def save_plant_params(path: str, kind: str, overrides: Mapping[str, Any], header: str = "") -> None:
    """Write the complete parameter set ``overrides`` gives (the defaults for what it does not state) as a
    ``--plant-params`` file (TOML or JSON by the suffix), ``header`` as its leading comment (TOML)."""

    mapping = params_to_mapping(params_from_mapping({**overrides, "kind": kind}))
    target = Path(path)
    if target.suffix.lower() == ".toml":
        comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
        target.write_text(comment + ("\n" if comment else "") + dumps_toml(mapping), encoding="utf-8")
    else:
        write_mapping(target, mapping)


def plant_preset(name: str) -> dict[str, Any]:
    """The tables of the shipped plant preset ``name`` (emulator/plant/presets, without ``kind``); KeyError
    naming the presets there are when there is none."""
    from emulator.plant.presets import load_preset

    mapping = params_to_mapping(load_preset(name))
    mapping.pop("kind")
    return mapping


def plant_preset_names() -> tuple[str, ...]:
    """The shipped plant presets, by name."""
    from emulator.plant.presets import preset_names

    return preset_names()


def plant_param_ranges() -> tuple[Any, ...]:
    """The physical range and source of every parameter a plant fit may move (:mod:`emulator.plant.ranges`:
    ``name`` dotted, ``low``, ``high``, ``scale``, ``source``)."""
    from emulator.plant.ranges import PHYSICAL_RANGES

    return PHYSICAL_RANGES


def valve_layouts() -> tuple[str, ...]:
    """The valve arrangements at rest the physical plant offers (``valves.layout``, without aliases)."""

    return tuple(name for name in VALVE_LAYOUTS if name != "5/3")


__all__ = [
    "FIRMWARE_ENV",
    "PLANT_IMPL_ENV",
    "PLANT_KINDS",
    "check_plant_params",
    "firmwares",
    "plant_impls",
    "plant_param_defaults",
    "plant_param_ranges",
    "plant_preset",
    "plant_preset_names",
    "prepare_firmware",
    "prepare_plant_impl",
    "save_plant_params",
    "valve_layouts",
]
