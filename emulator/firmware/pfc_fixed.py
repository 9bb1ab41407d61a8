"""PFC-O in the firmware's fixed-point arithmetic (:mod:`emulator.firmware.fixed`): the law the board runs.

The same two laws as :class:`emulator.firmware.pfc.PfcController` (the paper's PFC-O with its observer, and
the offset-free independent model; the equations are in :mod:`emulator.firmware.pfc`), computed as the
C99 core computes them (``firmware/src/pn_pfc.c``, ``pn_settings.c``): the three states in Q32, the gains
decoded from the bank's raw registers to 30-bit mantissas once per accepted write, every product floored,
every sum saturating. :class:`PfcController` stays the verification form (floats, the ``ideal_io``
board), which tests compare with a python-control simulation.

The tick measures in encoder counts (position) and in 1e-4 N (force, eq 40 exactly), so the gains are
decoded per count of those units (``unit_decimals``: 2 for counts of 0.01 mm, 4 for 1e-4 N): the model's
output gains (the C row) times 10^unit_decimals, the gains on the output (Pc, K_ob) divided by it. The
measured values enter the law as read, with no conversion per tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

from emulator.firmware.fixed import (
    ZERO_GAIN,
    Gain,
    gain_decimal,
    gain_difference,
    gain_product,
    q_add,
    q_mul,
    q_ratio,
    q_sub,
)
from protocol.c_tables import decimal_exponent
from protocol.register_map import (
    ACTUATOR_REGISTERS,
    BANK_A,
    BANK_C,
    BANK_KC,
    BANK_KOB,
    BANK_PC,
    GAIN_BANKS,
)


def _bank_decimals() -> tuple[int, int, int, int, int]:
    """k of the 10^-k scales of a bank's A, C, KC, PC and KOB rows; the same in every bank (the C core
    asserts it at compile time)."""
    by_address = {r.address: r for r in ACTUATOR_REGISTERS}
    found = set()
    for base in GAIN_BANKS.values():
        row = []
        for offset in (BANK_A, BANK_C, BANK_KC, BANK_PC, BANK_KOB):
            k = decimal_exponent(by_address[base + offset].scale)
            if k is None:
                raise ImportError(f"gain register at {base + offset:#x} has no 10^-k scale")
            row.append(k)
        found.add(tuple(row))
    if len(found) != 1:
        raise ImportError(f"the gain banks' scales differ: {sorted(found)}")
    return found.pop()  # type: ignore[return-value]


DEC_A, DEC_C, DEC_KC, DEC_PC, DEC_KOB = _bank_decimals()
A_ONE: Final = 10**DEC_A
"""A bank's A(1) = 1 + a1 + a2 + a3 in raw units of the A rows."""
B_ONE: Final = 10**DEC_C
"""One unit of the C rows' raw values."""


class FixedPfcController:
    """PFC-O on one gain bank in Q32: :meth:`output`, clamp and round, then :meth:`update` with the
    applied command (see :mod:`emulator.firmware.pfc` for the laws and the bumpless :meth:`reset`)."""

    __slots__ = ("a_sum", "b", "b_sum", "f", "g", "k", "kc", "offset_free", "pc", "x1", "x2", "x3")

    def __init__(self) -> None:
        self.x1 = self.x2 = self.x3 = 0
        self.f: tuple[Gain, Gain, Gain] = (ZERO_GAIN, ZERO_GAIN, ZERO_GAIN)
        self.b = self.kc = self.k = self.g = self.f
        self.pc: Gain = ZERO_GAIN
        self.a_sum = A_ONE
        self.b_sum = 0
        self.offset_free = True

    def configure(self, raw: Sequence[int], offset_free: bool, unit_decimals: int) -> None:
        """Decode a bank from its raw registers (A1..A3, C1..C3, KC1..KC3, PC, KOB1..KOB3, ...) for a
        measurement in units of 10^-unit_decimals of the model's output; the state is kept."""
        pc = gain_decimal(raw[BANK_PC], DEC_PC + unit_decimals)
        f, b, kc, k, g = [], [], [], [], []
        for i in range(3):
            a_i, b_i = raw[BANK_A + i], raw[BANK_C + i]
            f.append(gain_decimal(-a_i, DEC_A))
            b.append(gain_decimal(b_i, DEC_C - unit_decimals))
            kc.append(gain_decimal(raw[BANK_KC + i], DEC_KC))
            k.append(gain_decimal(raw[BANK_KOB + i], DEC_KOB + unit_decimals))
            g.append(gain_difference(kc[i], gain_product(pc, b[i])))
        self.f, self.b, self.kc, self.k, self.g = (tuple(v) for v in (f, b, kc, k, g))  # type: ignore[assignment]
        self.pc = pc
        self.a_sum = A_ONE + raw[BANK_A] + raw[BANK_A + 1] + raw[BANK_A + 2]
        self.b_sum = raw[BANK_C] + raw[BANK_C + 1] + raw[BANK_C + 2]
        self.offset_free = offset_free

    def clear(self) -> None:
        """The power-up state: x = 0."""
        self.x1 = self.x2 = self.x3 = 0

    def reset(self, y_num: int, y_den: int, u_num: int, u_den: int) -> None:
        """Bumpless re-initialisation at the measured output y_num / y_den (the model's unit) after the
        command u_num / u_den: the offset-free model at its rest state for that command (x_i = u / A(1)),
        the paper's observer at the rest state showing y (x_i = y / B(1)); 0 where that does not exist."""
        x = 0
        if self.offset_free:
            if self.a_sum != 0:
                x = q_ratio(u_num * A_ONE, u_den * self.a_sum)
        elif self.b_sum != 0:
            x = q_ratio(y_num * B_ONE, y_den * self.b_sum)
        self.x1 = self.x2 = self.x3 = x

    def _dot(self, gains: tuple[Gain, Gain, Gain]) -> int:
        return q_add(q_add(q_mul(gains[0], self.x1), q_mul(gains[1], self.x2)), q_mul(gains[2], self.x3))

    def output(self, r: int, y: int) -> int:
        """The unclamped command (q) for the reference ``r`` and the measurement ``y`` (q, measured units)."""
        if self.offset_free:
            return q_sub(q_mul(self.pc, q_sub(r, y)), self._dot(self.g))
        return q_sub(q_mul(self.pc, r), self._dot(self.kc))

    def update(self, u: int, y: int) -> None:
        """Advance one sample with the applied command ``u`` (q) and the measurement ``y`` (q)."""
        x1, x2 = self.x1, self.x2
        nx1 = q_add(self._dot(self.f), u)
        if self.offset_free:
            self.x1, self.x2, self.x3 = nx1, x1, x2
            return
        innovation = q_sub(y, self._dot(self.b))
        k = self.k
        self.x1 = q_add(nx1, q_mul(k[0], innovation))
        self.x2 = q_add(x1, q_mul(k[1], innovation))
        self.x3 = q_add(x2, q_mul(k[2], innovation))
