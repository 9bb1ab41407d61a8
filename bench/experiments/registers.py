"""Names of the registers the experiments write, checked against the protocol's table when they are used.

Values are written in engineering units (the client converts with the table's scale); enumerations
(``MODE``, ``EXC_KIND``) are written as their integer codes from :mod:`protocol.constants`.
"""

from __future__ import annotations

from typing import Final

from protocol.constants import DeviceKind
from protocol.register_model import Register
from protocol.registers import by_name, find_by_name

TABLES: Final = (DeviceKind.ACTUATOR, DeviceKind.FIXTURE)
"""The tables whose register names this module answers for."""


def __getattr__(name: str) -> str:
    """``registers.MODE == "MODE"``: any register name of the actuator or fixture table, checked at the
    moment it is used, so a kind can only name registers that exist and a new register needs no entry
    here (the protocol's table is the one list)."""
    for kind in TABLES:
        if find_by_name(kind, name) is not None:
            return name
    raise AttributeError(f"no actuator or fixture register named {name!r} in the protocol's table")


def actuator_register(name: str) -> Register:
    """The actuator register called ``name`` (raises the protocol's RegisterError when there is none)."""
    return by_name(name, DeviceKind.ACTUATOR)


def engineering_range(name: str) -> tuple[float, float]:
    """The register's [min, max] in its engineering unit (raw range times scale)."""
    reg = actuator_register(name)
    return reg.minimum * reg.scale, reg.maximum * reg.scale


def fixture_range(name: str) -> tuple[float, float]:
    """A fixture register's [min, max] in its engineering unit."""
    r = by_name(name, DeviceKind.FIXTURE)
    return r.minimum * r.scale, r.maximum * r.scale
