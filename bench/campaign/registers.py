"""Register settings in a campaign file: names, values and gain banks checked against the protocol's table.

Values are engineering units (the table's ``unit``); each must convert to a raw value in the register's
range. ``MODE`` and ``CLEAR_FAULTS`` belong to the experiment plans and may not be set here. Enumerated
registers also take their member name, e.g. ``CONTROL_LAW = "offset_free"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import IntEnum
from typing import Any

from bench.design.design import (
    DESIGN_FIRST_MOVE_FACTOR,
    DESIGN_REFERENCE_STEP,
    DesignParameterError,
    DesignRefused,
    design_pfc_o,
)
from bench.design.laws import law_name
from bench.design.registers import BANK_FIELDS, BANK_NAMES, VECTOR_FIELDS, design_bank, field_registers
from bench.design.statespace import companion_form
from bench.experiments import registers as reg
from protocol.constants import TICK_PERIOD_S, ControlLaw, DeviceKind, ExcitationKind
from protocol.errors import RegisterError
from protocol.registers import by_name
from protocol.values import to_raw

PLAN_OWNED: frozenset[str] = frozenset({reg.MODE, reg.CLEAR_FAULTS})
"""Registers the plans drive; a campaign cannot set them."""

ENUMS: Mapping[str, type[IntEnum]] = {reg.CONTROL_LAW: ControlLaw, reg.EXC_KIND: ExcitationKind}
"""Registers whose value may be written as an enumeration member's name."""

BANK_REQUIRED: tuple[str, ...] = ("a", "b", "kc", "pc", "kob")
"""A bank is written whole: model, PFC gains and observer gain together (psi and n are informational)."""

DESIGN_KEY = "observer_poles"
"""With it, a bank is designed rather than given: ``a``, ``b``, ``psi``, ``n`` and the observer poles are
stated, and :func:`bench.design.design.design_pfc_o` computes Kc, Pc and K_ob (eq 19 with the gains of
docs/paper.md, PFC law; eq 33) and checks the design (eq 22, 23 and the first move)."""

DESIGN_REQUIRED: tuple[str, ...] = ("a", "b", "psi", "n", DESIGN_KEY)
"""What a designed bank states."""

DESIGNED_FIELDS: tuple[str, ...] = ("kc", "pc", "kob")
"""The fields the designer computes for a designed bank."""

DESIGN_PWM_LIMIT: float = float(by_name(reg.PWM_LIMIT).maximum)
"""PWM limit of a designed bank's first-move check: the register's largest value, as ``pneumo-bench design``
assumes (a bank is designed once for the campaign, whatever PWM_LIMIT a column or experiment sets)."""

DESIGN_PARAMETER_KEYS: Mapping[str, tuple[str, str]] = {
    "horizon": ("psi", "no PFC law"),
    "observer_poles": (DESIGN_KEY, "no observer"),
}
"""The designer's parameter groups -> (the campaign key blamed, what is missing)."""

DESIGN_UNIT: Mapping[str, str] = {"position": "mm", "force": "N", "compliance": "N"}
"""Unit of each bank's reference, for the first-move check's message."""


class RegisterSettingError(ValueError):
    """A register setting is refused; ``key`` is the offending key relative to its table."""

    def __init__(self, key: str, reason: str) -> None:
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}")


def _enum_value(name: str, value: str) -> int:
    enum = ENUMS.get(name)
    if enum is None:
        raise RegisterSettingError(
            name, f"must be a number in {by_name(name).unit}, got the string {value!r}"
        )
    members = {m.name.lower(): int(m) for m in enum}
    try:
        return members[value.lower()]
    except KeyError:
        raise RegisterSettingError(name, f"unknown value {value!r} (one of: {', '.join(members)})") from None


def check_setting(name: str, value: Any) -> float:
    """The engineering value to write to actuator register ``name``, or :class:`RegisterSettingError`."""
    try:
        register = by_name(name, DeviceKind.ACTUATOR)
    except RegisterError:
        raise RegisterSettingError(name, "no actuator register of this name") from None
    if name in PLAN_OWNED:
        raise RegisterSettingError(name, "is set by the experiment plans, not by the campaign")
    if not register.writable:
        raise RegisterSettingError(name, "is read-only")
    if isinstance(value, str):
        value = _enum_value(name, value)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RegisterSettingError(name, f"must be a finite number in {register.unit}, got {value!r}")
    try:
        to_raw(register, float(value))
    except RegisterError as exc:
        raise RegisterSettingError(name, str(exc)) from None
    return float(value)


def check_settings(table: Mapping[str, Any]) -> dict[str, float]:
    """Every ``NAME = value`` of a register table checked (see :func:`check_setting`)."""
    return {name: check_setting(name, value) for name, value in table.items()}


def bank_settings(bank: str, table: Mapping[str, Any]) -> dict[str, float]:
    """A ``[gains.<bank>]`` table as register settings (e.g. ``a = [a1, a2, a3]`` -> POSITION_A1..A3), named
    by the one gain-bank codec (:mod:`bench.design.registers`)."""
    if bank not in BANK_NAMES:
        raise RegisterSettingError(bank, f"unknown gain bank (one of: {', '.join(BANK_NAMES)})")
    if DESIGN_KEY in table:
        table = designed_bank(bank, table)
    for key in table:
        if key not in BANK_FIELDS:
            raise RegisterSettingError(key, f"unknown gain key (known: {', '.join(sorted(BANK_FIELDS))})")
    missing = [k for k in BANK_REQUIRED if k not in table]
    if missing:
        raise RegisterSettingError(
            missing[0], f"a gain bank is written whole: {', '.join(BANK_REQUIRED)} are all required"
        )
    out: dict[str, float] = {}
    for key in BANK_FIELDS:
        if key not in table:
            continue
        names = field_registers(bank, key)
        if key not in VECTOR_FIELDS:
            try:
                out[names[0]] = check_setting(names[0], table[key])
            except RegisterSettingError as exc:
                raise RegisterSettingError(key, exc.reason) from None
            continue
        values = table[key]
        if not isinstance(values, list | tuple) or len(values) != len(names):
            raise RegisterSettingError(key, f"must be a list of {len(names)} numbers, got {values!r}")
        for i, (name, v) in enumerate(zip(names, values, strict=True)):
            try:
                out[name] = check_setting(name, v)
            except RegisterSettingError as exc:
                raise RegisterSettingError(f"{key}[{i}]", exc.reason) from None
    return out


def designed_bank(bank: str, table: Mapping[str, Any]) -> dict[str, Any]:
    """A designed ``[gains.<bank>]`` table (``a``, ``b``, ``psi``, ``n``, ``observer_poles``) as the bank's
    fields, computed by the designer on the companion form of eq 35 with delay 1: Kc, Pc for one
    coincidence point n (docs/paper.md "PFC law") and K_ob = place(A^T, C^T, poles)^T (eq 33).

    Refused, naming the key, when a value is missing or invalid, and naming the bank when the designer
    refuses the design under either law (eq 22 and 23; the offset-free law also needs a stable model; a
    first move above DESIGN_FIRST_MOVE_FACTOR x the PWM limit for the bank's DESIGN_REFERENCE_STEP), since
    the campaign may run the bank with either law."""
    given = {k for k in BANK_FIELDS if k in table and k not in DESIGN_REQUIRED}
    if given:
        raise RegisterSettingError(
            sorted(given)[0],
            f"a designed bank ({DESIGN_KEY} given) computes kc, pc and kob: do not state them",
        )
    missing = [k for k in DESIGN_REQUIRED if k not in table]
    if missing:
        raise RegisterSettingError(missing[0], f"a designed bank states {', '.join(DESIGN_REQUIRED)}")
    for key in ("a", "b", DESIGN_KEY):
        values = table[key]
        if not isinstance(values, list) or len(values) != 3 or not all(_is_number(v) for v in values):
            raise RegisterSettingError(key, f"must be a list of 3 numbers, got {values!r}")
    if not _is_number(table["psi"]):
        raise RegisterSettingError("psi", f"must be a number, got {table['psi']!r}")
    if isinstance(table["n"], bool) or not isinstance(table["n"], int):
        raise RegisterSettingError("n", f"must be an integer (the coincidence point), got {table['n']!r}")
    try:
        model = companion_form(table["a"], table["b"], nk=1)
    except ValueError as exc:
        raise RegisterSettingError("b", f"no model: {exc}") from None
    designs = []
    for law in ControlLaw:
        try:
            designs.append(
                design_pfc_o(
                    model,
                    ts_s=TICK_PERIOD_S,
                    psi=float(table["psi"]),
                    n=int(table["n"]),
                    observer_poles=[float(p) for p in table[DESIGN_KEY]],
                    law=law,
                    reference_step=DESIGN_REFERENCE_STEP[bank],
                    pwm_limit=DESIGN_PWM_LIMIT,
                    max_first_move_factor=DESIGN_FIRST_MOVE_FACTOR,
                    unit=DESIGN_UNIT[bank],
                )
            )
        except DesignParameterError as exc:
            key, problem = DESIGN_PARAMETER_KEYS.get(exc.parameter, (bank, "no design"))
            raise RegisterSettingError(key, f"{problem}: {exc}") from None
        except DesignRefused as exc:
            reason = f"design refused ({law_name(law)} law): {'; '.join(exc.reasons)}"
            raise RegisterSettingError(bank, reason) from None
    # the gains are the same under both laws (only the verdict differs): the first design's bank
    fields = design_bank(designs[0], bank).fields()
    out = {k: v for k, v in table.items() if k != DESIGN_KEY}
    out.update({k: list(v) if isinstance(v, tuple) else v for k, v in fields.items() if k in DESIGNED_FIELDS})
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
