"""The two PFC-O control laws the firmware runs (docs/paper.md "PFC law" and "Offset"), by name."""

from __future__ import annotations

from enum import StrEnum


class ControlLaw(StrEnum):
    """``paper``: u = Pc r - Kc x_hat with the Luenberger observer of eq (20) (the paper's PFC-O).
    ``offset_free``: the independent-model law u = Pc (r - y) - (Kc - Pc C) x_m, x_m(k+1) = A x_m + B u."""

    PAPER = "paper"
    OFFSET_FREE = "offset_free"


def parse_law(text: str) -> ControlLaw:
    """The law named by ``text`` (``paper`` or ``offset_free``/``offset-free``)."""
    key = text.strip().lower().replace("-", "_")
    try:
        return ControlLaw(key)
    except ValueError:
        names = ", ".join(law.value for law in ControlLaw)
        raise ValueError(f"unknown control law {text!r}: expected one of {names}") from None
