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

from bench.design.laws import ControlLaw as DesignLaw
from bench.design.observer import observer_gain
from bench.design.pfc import pfc_gains
from bench.design.stability import assess_stability
from bench.design.statespace import companion_form
from bench.experiments import registers as reg
from protocol.constants import ControlLaw, DeviceKind, ExcitationKind
from protocol.errors import RegisterError
from protocol.registers import by_name
from protocol.values import to_raw

PLAN_OWNED: frozenset[str] = frozenset({reg.MODE, reg.CLEAR_FAULTS})
"""Registers the plans drive; a campaign cannot set them."""

ENUMS: Mapping[str, type[IntEnum]] = {reg.CONTROL_LAW: ControlLaw, reg.EXC_KIND: ExcitationKind}
"""Registers whose value may be written as an enumeration member's name."""

BANKS: tuple[str, ...] = ("position", "force", "compliance")
"""The three gain banks (register prefixes POSITION_, FORCE_, COMPLIANCE_)."""

BANK_VECTORS: Mapping[str, str] = {"a": "A", "b": "C", "kc": "KC", "kob": "KOB"}
"""Campaign key of a 3-vector -> register infix: a1..a3 -> A1..A3, b1..b3 (the C row) -> C1..C3, ..."""

BANK_SCALARS: Mapping[str, str] = {"pc": "PC", "psi": "PSI", "n": "N"}
"""Campaign key of a scalar -> register suffix."""

BANK_REQUIRED: tuple[str, ...] = ("a", "b", "kc", "pc", "kob")
"""A bank is written whole: model, PFC gains and observer gain together (psi and n are informational)."""

DESIGN_KEY = "observer_poles"
"""With it, a bank is designed rather than given: ``a``, ``b``, ``psi``, ``n`` and the observer poles are
stated, and Kc, Pc, K_ob are computed by :mod:`bench.design` (eq 19 with the gains of docs/paper.md, PFC
law; eq 33)."""

DESIGN_REQUIRED: tuple[str, ...] = ("a", "b", "psi", "n", DESIGN_KEY)
"""What a designed bank states."""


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
    """A ``[gains.<bank>]`` table as register settings (e.g. ``a = [a1, a2, a3]`` -> POSITION_A1..A3)."""
    if bank not in BANKS:
        raise RegisterSettingError(bank, f"unknown gain bank (one of: {', '.join(BANKS)})")
    if DESIGN_KEY in table:
        table = designed_bank(bank, table)
    known = {*BANK_VECTORS, *BANK_SCALARS}
    for key in table:
        if key not in known:
            raise RegisterSettingError(key, f"unknown gain key (known: {', '.join(sorted(known))})")
    missing = [k for k in BANK_REQUIRED if k not in table]
    if missing:
        raise RegisterSettingError(
            missing[0], f"a gain bank is written whole: {', '.join(BANK_REQUIRED)} are all required"
        )
    prefix = bank.upper()
    out: dict[str, float] = {}
    for key, infix in BANK_VECTORS.items():
        if key not in table:
            continue
        values = table[key]
        if not isinstance(values, list) or len(values) != 3:
            raise RegisterSettingError(key, f"must be a list of 3 numbers, got {values!r}")
        for i, v in enumerate(values):
            try:
                out[f"{prefix}_{infix}{i + 1}"] = check_setting(f"{prefix}_{infix}{i + 1}", v)
            except RegisterSettingError as exc:
                raise RegisterSettingError(f"{key}[{i}]", exc.reason) from None
    for key, suffix in BANK_SCALARS.items():
        if key in table:
            try:
                out[f"{prefix}_{suffix}"] = check_setting(f"{prefix}_{suffix}", table[key])
            except RegisterSettingError as exc:
                raise RegisterSettingError(key, exc.reason) from None
    return out


def designed_bank(bank: str, table: Mapping[str, Any]) -> dict[str, Any]:
    """A designed ``[gains.<bank>]`` table (``a``, ``b``, ``psi``, ``n``, ``observer_poles``) completed with
    the gains the firmware runs: Kc, Pc for one coincidence point n (docs/paper.md "PFC law": Kc = (C A^n -
    psi^n C) / S, Pc = (1 - psi^n) / S) and K_ob = place(A^T, C^T, poles)^T (eq 33), on the companion form
    of eq 35 with delay 1. Refused, naming the key, when a value is missing or invalid, and naming the bank
    when the loop is not stable under either law (eq 22 and 23; the offset-free law also needs a stable
    model), since the campaign may run the bank with either."""
    given = {k for k in (*BANK_VECTORS, *BANK_SCALARS) if k in table and k not in DESIGN_REQUIRED}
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
    try:
        gains = pfc_gains(model, float(table["psi"]), int(table["n"]))
    except ValueError as exc:
        raise RegisterSettingError("psi", f"no PFC law: {exc}") from None
    try:
        k_ob = observer_gain(model, [float(p) for p in table[DESIGN_KEY]])
    except ValueError as exc:
        raise RegisterSettingError(DESIGN_KEY, f"no observer: {exc}") from None
    for law in DesignLaw:
        verdict = assess_stability(model, gains, k_ob, law)
        if not verdict.stable:
            reason = f"design refused ({law.value} law): {'; '.join(verdict.reasons)}"
            raise RegisterSettingError(bank, reason)
    out = {k: v for k, v in table.items() if k != DESIGN_KEY}
    out.update(kc=[float(v) for v in gains.kc], pc=float(gains.pc), kob=[float(v) for v in k_ob])
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
