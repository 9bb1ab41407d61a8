"""The host's one gain-bank codec: a design (or a bank's stated fields) <-> the bank's register values.

Each bank (POSITION, FORCE, COMPLIANCE) holds, in the protocol table's order, the model's A row a1..a3
(eq 35's first row is -a), its C row b1..b3, Kc (3), Pc, K_ob (3), psi and n (``protocol.register_map``
owns the offsets; the register names come from its table, never spelled here). The board runs three
states: a model of lower order is padded with zeros (a pole at 0 that nothing observes or excites, so the
loop's other eigenvalues are unchanged); a model with more states cannot be loaded and is refused. The
control law goes to CONTROL_LAW (global), as the raw value of :class:`protocol.constants.ControlLaw`.

Design apply, campaign files (``[gains.<bank>]``) and the report's python-control reference all go through
this module, so a bank is mapped to registers in one place only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from bench.design.design import Design
from bench.design.pfc import PfcGains, step_gain
from bench.design.statespace import StateSpace
from protocol.constants import ControlLaw, DeviceKind
from protocol.errors import RegisterError
from protocol.register_map import BANK_A, BANK_C, BANK_KC, BANK_KOB, BANK_N, BANK_PC, BANK_PSI, GAIN_BANKS
from protocol.registers import by_address
from protocol.values import to_engineering, to_raw

BANK_NAMES: tuple[str, ...] = tuple(name.lower() for name in GAIN_BANKS)
"""Bank names as the command line and campaign files spell them: position, force, compliance."""

BANK_FIELDS: Mapping[str, tuple[int, int]] = MappingProxyType(
    {
        "a": (BANK_A, BANK_C - BANK_A),
        "b": (BANK_C, BANK_KC - BANK_C),
        "kc": (BANK_KC, BANK_PC - BANK_KC),
        "pc": (BANK_PC, 1),
        "kob": (BANK_KOB, BANK_PSI - BANK_KOB),
        "psi": (BANK_PSI, 1),
        "n": (BANK_N, 1),
    }
)
"""A bank's fields in table order -> (offset in the bank, registers). ``b`` is the model's C row."""

VECTOR_FIELDS: tuple[str, ...] = ("a", "b", "kc", "kob")
"""The fields that hold one value per model state."""

CONTROL_LAW_REGISTER = "CONTROL_LAW"


def bank_prefix(bank: str) -> str:
    """The register prefix of ``bank`` (``"position"`` -> ``"POSITION"``); ValueError for another name."""
    prefix = bank.upper()
    if prefix not in GAIN_BANKS:
        raise ValueError(f"unknown gain bank {bank!r}: expected one of {', '.join(BANK_NAMES)}")
    return prefix


def board_states(bank: str) -> int:
    """How many model states the bank holds (the A row's registers)."""
    bank_prefix(bank)
    return BANK_FIELDS["a"][1]


def field_registers(bank: str, field: str) -> tuple[str, ...]:
    """The register names of one field of ``bank`` (e.g. ``("POSITION_KC1", "POSITION_KC2", ...)``)."""
    start = GAIN_BANKS[bank_prefix(bank)]
    offset, count = BANK_FIELDS[field]
    return tuple(by_address(DeviceKind.ACTUATOR, start + offset + i).name for i in range(count))


def bank_registers(bank: str) -> tuple[str, ...]:
    """Every register of ``bank``, in table order."""
    return tuple(name for field in BANK_FIELDS for name in field_registers(bank, field))


@dataclass(frozen=True, slots=True)
class GainBank:
    """One gain bank as the board holds it: the model's A row and C row (eq 35), the PFC gains (eq 19 as
    corrected in docs/paper.md, "PFC law") and the observer gain K_ob (a column, eq 33), each vector one
    value per board state."""

    a: tuple[float, ...]
    """A(z^-1) = 1 + a1 z^-1 + a2 z^-2 + a3 z^-3."""
    b: tuple[float, ...]
    """B(z^-1) = b1 z^-1 + b2 z^-2 + b3 z^-3 (the C row of eq 35)."""
    gains: PfcGains
    kob: tuple[float, ...]

    @property
    def kc(self) -> tuple[float, ...]:
        """Kc = (C A^n - psi^n C) / S."""
        return self.gains.kc

    @property
    def pc(self) -> float:
        """Pc = (1 - psi^n) / S."""
        return self.gains.pc

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(A, B, C) of eq 35's companion form as 2-D A and 1-D B and C, built explicitly (docs/paper.md,
        "State space": never through ``control.tf2ss``)."""
        size = len(self.a)
        a_mat = np.zeros((size, size))
        a_mat[0, :] = [-v for v in self.a]
        a_mat[1:, :-1] = np.eye(size - 1)
        b_vec = np.zeros(size)
        b_vec[0] = 1.0
        return a_mat, b_vec, np.array(self.b, dtype=float)

    def model(self) -> StateSpace:
        """The bank's model as a :class:`StateSpace`."""
        a_mat, b_vec, c_vec = self.matrices()
        return StateSpace(a=a_mat, b=b_vec.reshape(-1, 1), c=c_vec.reshape(1, -1))

    def fields(self) -> dict[str, tuple[float, ...] | float]:
        """The bank's fields by name (:data:`BANK_FIELDS`), n as a number like every register value."""
        return {
            "a": self.a,
            "b": self.b,
            "kc": self.gains.kc,
            "pc": self.gains.pc,
            "kob": self.kob,
            "psi": self.gains.psi,
            "n": float(self.gains.n),
        }


def _padded(values: tuple[float, ...] | list[float], size: int, what: str) -> tuple[float, ...]:
    if len(values) > size:
        raise ValueError(f"{what} has {len(values)} entries: the board's gain bank holds {size} states")
    return (*values, *([0.0] * (size - len(values))))


def design_bank(design: Design, bank: str) -> GainBank:
    """``design`` as the board's ``bank`` holds it, zero-padded to the board's states; ValueError when the
    design has more states than the bank."""
    prefix = bank_prefix(bank)
    size = board_states(bank)
    order = design.model.order
    if order > size:
        raise ValueError(
            f"the design has {order} states but the board's {prefix} bank holds {size}: "
            "choose a structure with max(na, nk + nb - 1) <= 3"
        )
    gains = design.gains
    return GainBank(
        a=_padded([-v for v in design.model.a[0, :]], size, "model A row"),
        b=_padded(list(design.model.c[0, :]), size, "model C row"),
        gains=PfcGains(n=gains.n, psi=gains.psi, s=gains.s, kc=_padded(gains.kc, size, "Kc"), pc=gains.pc),
        kob=_padded(design.k_ob, size, "K_ob"),
    )


def encode_bank(gain_bank: GainBank, bank: str) -> dict[str, float]:
    """Engineering values for every register of ``bank`` (name -> value), in table order."""
    values: dict[str, float] = {}
    for field, value in gain_bank.fields().items():
        names = field_registers(bank, field)
        items = value if isinstance(value, tuple) else (value,)
        if len(items) != len(names):
            raise ValueError(f"{field} has {len(items)} entries: the {bank.upper()} bank holds {len(names)}")
        values.update(zip(names, (float(v) for v in items), strict=True))
    return values


def bank_values(design: Design, bank: str) -> dict[str, float]:
    """Engineering values for every register of ``bank`` (name -> value), zero-padded to the board's size."""
    return encode_bank(design_bank(design, bank), bank)


def bank_raw_values(design: Design, bank: str) -> dict[str, int]:
    """Raw register values of :func:`bank_values`, each quantised and range-checked by the protocol table.

    Raises ValueError naming the register, its value and its range when one does not fit.
    """
    raw: dict[str, int] = {}
    for name, value in bank_values(design, bank).items():
        try:
            raw[name] = to_raw(name, value)
        except RegisterError as exc:
            raise ValueError(f"design does not fit the {bank.upper()} bank: {exc}") from None
    return raw


def design_raw_values(design: Design, bank: str) -> dict[str, int]:
    """What a download writes: the bank's raw values and CONTROL_LAW selecting the design's law."""
    raw = bank_raw_values(design, bank)
    raw[CONTROL_LAW_REGISTER] = int(design.law)
    return raw


def decode_raw(raw: Mapping[str, int]) -> dict[str, float]:
    """Raw register values back to engineering values (what the firmware decodes)."""
    return {name: to_engineering(name, value) for name, value in raw.items()}


def bank_from_registers(registers: Mapping[str, float], bank: str) -> GainBank:
    """The gain bank ``bank`` from engineering register values (e.g. a run's register snapshot)."""
    values: dict[str, tuple[float, ...]] = {}
    for field in BANK_FIELDS:
        names = field_registers(bank, field)
        try:
            values[field] = tuple(float(registers[name]) for name in names)
        except KeyError as exc:
            raise ValueError(f"register snapshot lacks {exc.args[0]} of the {bank} gain bank") from None
    (pc,), (psi,), (n_value,) = values["pc"], values["psi"], values["n"]
    n = int(n_value)
    gains = PfcGains(n=n, psi=psi, s=math.nan, kc=values["kc"], pc=pc)
    decoded = GainBank(a=values["a"], b=values["b"], gains=gains, kob=values["kob"])
    # S is no register: the bank's own model gives it (eq 11)
    return dataclasses.replace(decoded, gains=dataclasses.replace(gains, s=step_gain(decoded.model(), n)))


def decode_bank(raw: Mapping[str, int], bank: str) -> GainBank:
    """The gain bank ``bank`` from raw register values (e.g. a read-back)."""
    names = set(bank_registers(bank))
    return bank_from_registers(decode_raw({k: v for k, v in raw.items() if k in names}), bank)


def law_from_register(value: float) -> ControlLaw:
    """The CONTROL_LAW register's value as a law (a value other than the paper's selects the default)."""
    return ControlLaw.PAPER if int(value) == int(ControlLaw.PAPER) else ControlLaw.OFFSET_FREE
