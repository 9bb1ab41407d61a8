"""The emulated PSoC board: firmware loop, I2C bus, pneumatic plant, pty and TCP endpoints.

The public surface a host program may rely on (the bench's launcher starts ``python -m emulator``): the
command line, the plant kinds and firmwares it accepts (and the environment variable that chooses the
firmware of every emulator a program starts), and the check its ``--plant-params`` file goes through, so
that a host can refuse a parameter set before it starts anything.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from emulator.plant.factory import KINDS as PLANT_KINDS

FIRMWARE_ENV = "PNEUMO_EMULATOR_FIRMWARE"
"""Environment variable giving the emulator's default firmware (``--firmware`` overrides it), so that a
program that starts emulators (the bench's campaign runner, a sweep's workers) chooses their firmware
without a flag of its own."""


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
    from emulator.plant.params import params_from_mapping

    params_from_mapping({**overrides, "kind": kind})


def plant_param_defaults(kind: str) -> dict[str, Any]:
    """The default parameter set of plant ``kind`` as the tables of a ``--plant-params`` file."""
    from emulator.plant.params import params_from_mapping, params_to_mapping

    mapping = params_to_mapping(params_from_mapping({"kind": kind}))
    mapping.pop("kind")
    return mapping


__all__ = [
    "FIRMWARE_ENV",
    "PLANT_KINDS",
    "check_plant_params",
    "firmwares",
    "plant_param_defaults",
    "prepare_firmware",
]
