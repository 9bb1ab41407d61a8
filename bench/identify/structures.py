"""ARX structures [na nb nk] (eq 1, MATLAB's order convention, docs/paper.md) and the grid of them to try.

Written "na-nb-nk" as in the paper ("3-3-1"); a grid is a comma-separated list of structures and ranges
"LOW..HIGH", a range meaning every combination with each order between LOW's and HIGH's
(``2-2-1..3-3-1`` = 2-2-1, 2-3-1, 3-2-1, 3-3-1).
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass

from bench.identify.errors import DataError

_STRUCTURE = re.compile(r"^\s*(\d+)-(\d+)-(\d+)\s*$")


@dataclass(frozen=True, order=True)
class Structure:
    """ARX orders: na A coefficients, nb B coefficients, input delay nk samples."""

    na: int
    nb: int
    nk: int

    def __post_init__(self) -> None:
        if self.na < 1 or self.nb < 1 or self.nk < 0:
            raise DataError(f"ARX structure {self.na}-{self.nb}-{self.nk}: need na >= 1, nb >= 1 and nk >= 0")

    @property
    def n_params(self) -> int:
        """d = na + nb, the number of estimated parameters (eq 2, docs/paper.md)."""
        return self.na + self.nb

    def __str__(self) -> str:
        return f"{self.na}-{self.nb}-{self.nk}"


def parse_structure(text: str) -> Structure:
    """``"3-3-1"`` -> Structure(3, 3, 1); DataError naming the text otherwise."""
    match = _STRUCTURE.match(text)
    if not match:
        raise DataError(f"ARX structure {text!r}: expected na-nb-nk, e.g. 3-3-1")
    na, nb, nk = (int(g) for g in match.groups())
    return Structure(na, nb, nk)


def parse_structures(spec: str) -> list[Structure]:
    """A grid spec (``"2-2-1..3-3-1"``, ``"2-2-1,3-3-1"``, ``"1-1-1..4-4-1,2-2-2"``) -> sorted structures."""
    found: set[Structure] = set()
    for item in spec.split(","):
        if not item.strip():
            raise DataError(f"structure list {spec!r} has an empty item")
        if ".." in item:
            low_text, _, high_text = item.partition("..")
            low, high = parse_structure(low_text), parse_structure(high_text)
            if low.na > high.na or low.nb > high.nb or low.nk > high.nk:
                raise DataError(
                    f"structure range {item.strip()!r}: every order of {low} must be <= that of {high}"
                )
            for na, nb, nk in itertools.product(
                range(low.na, high.na + 1), range(low.nb, high.nb + 1), range(low.nk, high.nk + 1)
            ):
                found.add(Structure(na, nb, nk))
        else:
            found.add(parse_structure(item))
    return sorted(found)
