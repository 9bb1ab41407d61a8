"""Who holds each board's control in this host: one owner per board, optionally on a lease.

The board's host watchdog is the enforcement (docs/protocol.md, "Ownership"): a board goes safe within its
WATCHDOG_MS unless frames for it keep arriving. The client keeps the watchdog of every board held here fed
(:class:`bench.client.BoardClient`), so a board is under control exactly while an owner holds it: a command
while it runs, a campaign, the MQTT bridge for the length of a command lease, a dashboard tab. When the
owner lets go (it releases, its process ends, its lease lapses) nothing feeds the board any more and it
goes safe.

Pure bookkeeping: time is passed in (host monotonic seconds), nothing is sent from here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass


class BoardHeld(Exception):
    """Another owner holds the board's control."""

    def __init__(self, board: int, holder: str, wanted_by: str) -> None:
        self.board = board
        self.holder = holder
        super().__init__(f"board 0x{board:02X} is held by {holder}; {wanted_by} cannot take it")


@dataclass
class Claim:
    """One board's owner and when its lease ends (``inf`` for no lease)."""

    board: int
    owner: str
    expires_s: float = math.inf


class Ownership:
    """The claims of one host on its boards."""

    def __init__(self) -> None:
        self._claims: dict[int, Claim] = {}

    def claim(self, boards: Iterable[int], owner: str, now_s: float, lease_s: float | None = None) -> None:
        """``owner`` takes (or, holding them already, renews) the boards; refused, changing nothing, if
        another owner holds one of them."""
        wanted = list(boards)
        for board in wanted:
            held = self._claims.get(board)
            if held is not None and held.owner != owner and held.expires_s > now_s:
                raise BoardHeld(board, held.owner, owner)
        expires = math.inf if lease_s is None else now_s + lease_s
        for board in wanted:
            self._claims[board] = Claim(board, owner, expires)

    def release(self, boards: Iterable[int] | None, owner: str) -> list[int]:
        """``owner`` lets go of ``boards`` (None: all it holds); returns the boards released."""
        released = []
        for board, claim in list(self._claims.items()):
            if claim.owner == owner and (boards is None or board in set(boards)):
                del self._claims[board]
                released.append(board)
        return released

    def lapse(self, now_s: float) -> list[Claim]:
        """Drop and return the claims whose lease has ended."""
        ended = [claim for claim in self._claims.values() if claim.expires_s <= now_s]
        for claim in ended:
            del self._claims[claim.board]
        return ended

    def held(self) -> tuple[int, ...]:
        """The boards some owner holds, ascending."""
        return tuple(sorted(self._claims))

    def next_expiry_s(self) -> float:
        """When the first lease ends (``inf`` if none)."""
        return min((c.expires_s for c in self._claims.values()), default=math.inf)
