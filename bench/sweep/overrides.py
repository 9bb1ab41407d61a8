"""What a sweep parameter's name addresses in a campaign, and the campaign one task runs.

A name is one of::

    plant.<section>.<field>          a parameter of the column's emulated plant (docs/plant.md), e.g.
                                     plant.friction.viscous_n_s_m, plant.cylinder.bore_mm
    plant.<section>.<field>[<i>]     one element of a list-valued plant parameter
    registers.<NAME>                 an actuator register in engineering units (docs/protocol.md), e.g.
                                     registers.PWM_DEADZONE
    gains.<bank>.psi                 the design of a gain bank the campaign designs (observer_poles given):
    gains.<bank>.n                   psi, the coincidence point n (docs/paper.md, PFC law) and one
    gains.<bank>.observer_poles[<i>] observer pole (docs/paper.md, Observer); Kc, Pc and K_ob follow

A task's campaign is the base campaign cut to the sweep's column and experiments
(:func:`bench.campaign.subset.subset_campaign`), with the task's seed and
each parameter's value written where the campaign's loader will read it: a plant parameter into the column's
``plant_params`` (and into an experiment's own ``plant_params`` when that sets the same parameter, so the
sweep's value wins everywhere), a register into the column's registers (and an experiment's, likewise), a
design value into its ``[gains.<bank>]`` table. The campaign's loader then validates it as any file.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.campaign.loader import load_campaign
from bench.campaign.registers import (
    DESIGN_KEY,
    PLAN_OWNED,
    RegisterSettingError,
    bank_settings,
    check_setting,
)
from bench.campaign.schema import CampaignSpec, merge_tables
from bench.campaign.subset import subset_campaign
from bench.design.registers import BANK_NAMES
from bench.launcher import plant_param_defaults, plant_param_error
from bench.sweep import tomlfile
from protocol.constants import DeviceKind
from protocol.errors import RegisterError
from protocol.registers import by_name

SECTIONS: tuple[str, ...] = ("plant", "registers", "gains")
"""What a parameter name may address."""

DESIGN_FIELDS: Mapping[str, int | None] = {"psi": None, "n": None, DESIGN_KEY: 3}
"""Design values of a gain bank a sweep may vary -> the length of the list an index selects in (None: a
scalar)."""

NAME_PATTERN = re.compile(r"^(?P<path>[A-Za-z0-9_]+(?:\.[A-Za-z0-9_]+)+)(?:\[(?P<index>[0-9]+)\])?$")


class TargetError(ValueError):
    """A parameter name or value cannot be used; the message says why, ``name`` which parameter (dotted, as
    a sweep names it) when one is to blame."""

    def __init__(self, message: str, name: str | None = None) -> None:
        super().__init__(message)
        self.name = name


@dataclass(frozen=True, slots=True)
class Target:
    """The parsed address of a parameter: its section, the keys below it and an optional list index."""

    section: str
    path: tuple[str, ...]
    index: int | None = None

    @property
    def name(self) -> str:
        index = "" if self.index is None else f"[{self.index}]"
        return ".".join((self.section, *self.path)) + index


def parse_target(name: str) -> Target:
    """The address ``name`` spells (its syntax and section only; :func:`check_target` checks it exists)."""
    m = NAME_PATTERN.match(name)
    if not m:
        raise TargetError(
            f"{name!r} is not a parameter name (section.key..., e.g. plant.friction.viscous_n_s_m, "
            "registers.PWM_DEADZONE, gains.position.psi)"
        )
    section, *path = m.group("path").split(".")
    index = None if m.group("index") is None else int(m.group("index"))
    if section not in SECTIONS:
        raise TargetError(f"unknown section {section!r} in {name!r} (one of: {', '.join(SECTIONS)})")
    target = Target(section, tuple(path), index)
    if section == "registers" and (len(path) != 1 or index is not None):
        raise TargetError(f"{name!r}: a register is named registers.<NAME>, e.g. registers.PWM_DEADZONE")
    if section == "gains" and len(path) != 2:
        raise TargetError(f"{name!r}: a design value is named gains.<bank>.<psi|n|observer_poles[i]>")
    return target


def check_target(target: Target, base: Mapping[str, Any], column: str, plant_kind: str) -> None:
    """Refuse a target that addresses nothing in ``base`` (the base campaign's parsed TOML) for a sweep on
    ``column``, whose emulated plant is ``plant_kind``."""
    if target.section == "plant":
        _check_plant_target(target, plant_kind)
    elif target.section == "registers":
        reg_name = target.path[0]
        try:
            register = by_name(reg_name, DeviceKind.ACTUATOR)
        except RegisterError:
            raise TargetError(
                f"{target.name}: no actuator register of that name (docs/protocol.md)"
            ) from None
        if reg_name in PLAN_OWNED:
            raise TargetError(f"{target.name}: is set by the experiment plans, not by a campaign")
        if not register.writable:
            raise TargetError(f"{target.name}: is read-only")
    else:
        bank, field = target.path
        if bank not in BANK_NAMES:
            raise TargetError(f"{target.name}: unknown gain bank {bank!r} (one of: {', '.join(BANK_NAMES)})")
        table = base.get("gains", {}).get(bank)
        if not isinstance(table, Mapping) or DESIGN_KEY not in table:
            raise TargetError(
                f"{target.name}: the base campaign does not design [gains.{bank}] (it states no "
                f"{DESIGN_KEY}); only a designed bank's psi, n and observer poles can be varied"
            )
        if field not in DESIGN_FIELDS:
            raise TargetError(f"{target.name}: a design value is one of {', '.join(DESIGN_FIELDS)}")
        length = DESIGN_FIELDS[field]
        if length is None and target.index is not None:
            raise TargetError(f"{target.name}: {field} is a number, not a list")
        if length is not None and (target.index is None or target.index >= length):
            raise TargetError(f"{target.name}: name one of the {length} poles, {field}[0] to [{length - 1}]")


def _check_plant_target(target: Target, plant_kind: str) -> None:
    node: Any = plant_param_defaults(plant_kind)
    walked = ["plant"]
    for key in target.path:
        if not isinstance(node, Mapping) or key not in node:
            known = ", ".join(sorted(node)) if isinstance(node, Mapping) else "nothing (it is a value)"
            raise TargetError(
                f"{target.name}: the {plant_kind} plant has no parameter {'.'.join([*walked, key])!r} "
                f"({'.'.join(walked)} has: {known}; docs/plant.md)"
            )
        node = node[key]
        walked.append(key)
    if isinstance(node, Mapping):
        raise TargetError(f"{target.name}: is a section of the plant's parameters: {', '.join(node)}")
    if target.index is not None and not (isinstance(node, list) and target.index < len(node)):
        raise TargetError(f"{target.name}: {'.'.join(walked)} is not a list with an element {target.index}")
    if target.index is None and isinstance(node, list):
        raise TargetError(f"{target.name}: is a list; name one element, e.g. {target.name}[0]")


def plant_default(target: Target, plant_kind: str) -> Any:
    """The default value of a plant parameter (the nominal plant, docs/plant.md)."""
    node: Any = plant_param_defaults(plant_kind)
    for key in target.path:
        node = node[key]
    return node if target.index is None else node[target.index]


def nominal_value(target: Target, base: Mapping[str, Any], column: str, plant_kind: str) -> Any:
    """What the base campaign runs for ``target`` on ``column`` (None for a register it leaves alone)."""
    if target.section == "plant":
        node: Any = base.get("columns", {}).get(column, {}).get("plant_params", {})
        for key in target.path:
            if not isinstance(node, Mapping) or key not in node:
                return plant_default(target, plant_kind)
            node = node[key]
        return node if target.index is None else node[target.index]
    if target.section == "registers":
        name = target.path[0]
        col = base.get("columns", {}).get(column, {}).get("registers", {})
        return col.get(name, base.get("device", {}).get(name))
    bank, field = target.path
    value = base["gains"][bank][field]
    return value if target.index is None else value[target.index]


# --- the campaign of one task ------------------------------------------------------------------------------
def _set_path(
    table: dict[str, Any], path: Sequence[str], index: int | None, value: Any, default: Any
) -> None:
    """``table[path...] = value`` (tables created on the way; ``index`` replaces one list element, the list
    taken from the table or, when absent, from ``default``)."""
    for key in path[:-1]:
        table = table.setdefault(key, {})
    last = path[-1]
    if index is None:
        table[last] = value
        return
    items = list(table.get(last, default))
    items[index] = value
    table[last] = items


def _has_path(table: Mapping[str, Any], path: Sequence[str]) -> bool:
    node: Any = table
    for key in path:
        if not isinstance(node, Mapping) or key not in node:
            return False
        node = node[key]
    return True


def task_campaign(
    base: Mapping[str, Any],
    *,
    name: str,
    seed: int,
    column: str,
    experiments: Sequence[str],
    assignments: Sequence[tuple[Target, Any]],
) -> dict[str, Any]:
    """The campaign one task runs (a new mapping; ``base`` is unchanged): see the module docstring."""
    data = subset_campaign(base, column=column, experiments=experiments)
    head = data.setdefault("campaign", {})
    head["name"] = name
    head["seed"] = seed
    col = data["columns"][column]
    kept = data["experiment"]
    plant_kind = col["plant"]
    for target, value in assignments:
        if target.section == "plant":
            default = _plant_list(target, plant_kind) if target.index is not None else None
            _set_path(col.setdefault("plant_params", {}), target.path, target.index, value, default)
            for entry in kept:
                if _has_path(entry.get("plant_params", {}), target.path):
                    _set_path(entry["plant_params"], target.path, target.index, value, default)
        elif target.section == "registers":
            reg_name = target.path[0]
            col.setdefault("registers", {})[reg_name] = value
            for entry in kept:
                if reg_name in entry.get("registers", {}):
                    entry["registers"][reg_name] = value
        else:
            bank, field = target.path
            _set_path(data["gains"][bank], (field,), target.index, value, data["gains"][bank].get(field, ()))
    return data


def load_task_campaign(data: Mapping[str, Any], path: Path) -> CampaignSpec:
    """A task's campaign as its worker runs it: written as TOML at ``path`` and read back by the campaign
    loader (CampaignError when the loader refuses it; ``sweep check`` does the same with the nominal one)."""
    path.write_text(tomlfile.dumps(data))
    return load_campaign(path)


def _plant_list(target: Target, plant_kind: str) -> list[Any]:
    node: Any = plant_param_defaults(plant_kind)
    for key in target.path:
        node = node[key]
    return list(node)


def check_task_campaign(data: Mapping[str, Any], column: str, targets: Sequence[Target]) -> None:
    """Refuse a task's campaign whose varied values the plant or the registers would refuse; a gain design
    the designer refuses is not refused here (that is what a design sweep finds out: the task records it).

    Raises :class:`TargetError` naming the parameter."""
    col = data["columns"][column]
    plant_kind = col["plant"]
    sections = {t.section for t in targets}
    if "plant" in sections:
        tables = [col.get("plant_params", {})]
        tables += [merge_tables(tables[0], e.get("plant_params", {})) for e in data.get("experiment", [])]
        for table in tables:
            try:
                plant_param_error(plant_kind, table)
            except ValueError as exc:
                blamed = getattr(exc, "name", None)
                raise TargetError(str(exc), f"plant.{blamed}" if blamed else None) from None
    for target in targets:
        if target.section == "registers":
            reg_name = target.path[0]
            try:
                check_setting(reg_name, col["registers"][reg_name])
            except RegisterSettingError as exc:
                raise TargetError(f"{target.name}: {exc.reason}", target.name) from None
    for bank in sorted({t.path[0] for t in targets if t.section == "gains"}):
        try:
            bank_settings(bank, data["gains"][bank])
        except RegisterSettingError as exc:
            if exc.key == bank:  # the designer refused the design: a finding of the sweep, not a bad file
                continue
            blamed = f"gains.{bank}.{exc.key}"
            raise TargetError(f"{blamed}: {exc.reason}", blamed) from None
