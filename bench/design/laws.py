"""The two PFC-O control laws by name (docs/paper.md "PFC law" and "Offset").

The law is one type on both sides of the wire, :class:`protocol.constants.ControlLaw` (the CONTROL_LAW
register's values): ``PAPER``, u = Pc r - Kc x_hat with the Luenberger observer of eq (20); ``OFFSET_FREE``,
the independent-model law u = Pc (r - y) - (Kc - Pc C) x_m, x_m(k+1) = A x_m + B u. People and files name
them ``paper`` and ``offset_free``; this module turns names into members and back.
"""

from __future__ import annotations

from protocol.constants import ControlLaw


def law_name(law: ControlLaw) -> str:
    """The name files and the command line use for ``law``: ``paper`` or ``offset_free``."""
    return ControlLaw(law).name.lower()


def parse_law(text: str) -> ControlLaw:
    """The law named by ``text`` (``paper`` or ``offset_free``/``offset-free``, any case)."""
    key = text.strip().lower().replace("-", "_")
    for law in ControlLaw:
        if law_name(law) == key:
            return law
    names = ", ".join(law_name(law) for law in ControlLaw)
    raise ValueError(f"unknown control law {text!r}: expected one of {names}")
