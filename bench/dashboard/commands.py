"""Commands from a dashboard tab: the MQTT commands' guards, held through the ownership model on a lease.

A command is refused unless its board was named in ``--enable-commands`` (``COMMANDS_DISABLED``), and its
payload is validated exactly as an MQTT command's (:func:`bench.mqtt.commands.parse_command`: the protocol's
register table; a bad value is answered ``OUT_OF_RANGE`` and never sent). Before anything is written the
tab takes the board (``BoardClient.claim`` as the owner ``dashboard tab <id>``, with a lease): a board that
another owner holds - a campaign's run, another tab - is answered ``BOARD_HELD`` and left alone. While the
lease runs the client keeps the board's host watchdog fed; the open tab renews it every second; when the
tab closes (or loses the server for longer than the lease) the lease lapses and the board is put idle.

``clear_faults`` clears the board's latched faults (held and guarded like the others: a board with a
latched fault refuses every active mode). ``stop`` (and stop-all) always works on an enabled board: it does
not wait behind other commands, releases every dashboard lease of the board and writes MODE idle, even while
another owner holds it - a stop is the one command that must never be refused. A command in flight when a
stop came is followed by a second stop. After every applied command the written registers are read back
from the board and answered with it.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

from bench.client.ownership import BoardHeld, Claim
from bench.mqtt.commands import (
    COMMANDS_DISABLED,
    DEFAULT_LEASE_MS,
    LINK_ERROR,
    MAX_LEASE_MS,
    RENEW,
    STOP,
    CommandError,
    parse_command,
)
from bench.mqtt.topics import TopicError, format_board, parse_board
from protocol.constants import ErrorCode, Mode

STOP_ALL: Final = "stop_all"
"""Every enabled board idle at once (the page's stop-all button)."""
CLEAR_FAULTS: Final = "clear_faults"
"""Clear the board's latched faults (a board with one refuses every active mode with FAULT_ACTIVE)."""
READ_BACK: Final[dict[str, str]] = {"CLEAR_FAULTS": "FAULTS"}
"""A write-only register written is answered with what it acts on."""
BOARD_HELD: Final = "BOARD_HELD"
NO_SUCH_BOARD: Final = "NO_SUCH_BOARD"
BAD_VALUE: Final = "BAD_VALUE"
RENEW_S: Final = 1.0
"""How often an open tab renews its leases (a third of the default lease)."""
OWNER_PREFIX: Final = "dashboard tab "

log = logging.getLogger(__name__)


class CommandClient(Protocol):
    """What the service needs of a :class:`bench.client.BoardClient`."""

    async def claim(
        self,
        boards: Collection[int],
        owner: str = ...,
        *,
        lease_s: float | None = ...,
        on_lapse: Callable[[Claim], Any] | None = ...,
    ) -> None: ...

    async def release(self, boards: Collection[int] | None = ..., owner: str = ...) -> list[int]: ...

    async def write(self, address: int, values: Mapping[str, float]) -> int: ...

    async def read(self, address: int, names: Collection[str]) -> dict[str, float | int]: ...


@dataclass(slots=True)
class CommandStats:
    received: int = 0
    applied: int = 0
    rejected: int = 0
    by_code: dict[str, int] = field(default_factory=dict)


StateCallback = Callable[[int, dict[str, Any]], None]
"""Told ``(board, facts)`` when a board's lease changes (the hub shows them on the board's tile)."""


class DashboardCommands:
    """The commands of every tab of one dashboard server (module doc)."""

    def __init__(
        self,
        client: CommandClient,
        enabled: Collection[int],
        known: Collection[int],
        *,
        lease_ms: int = DEFAULT_LEASE_MS,
        max_lease_ms: int = MAX_LEASE_MS,
        on_state: StateCallback | None = None,
    ) -> None:
        extra = sorted(set(enabled) - set(known))
        if extra:
            raise ValueError(
                f"--enable-commands names {', '.join(format_board(b) for b in extra)}, which the dashboard "
                f"does not stream (boards: {', '.join(format_board(b) for b in sorted(known))})"
            )
        self._client = client
        self.enabled = frozenset(enabled)
        self.known = frozenset(known)
        self.lease_ms = lease_ms
        self.max_lease_ms = max_lease_ms
        self._on_state = on_state
        self._locks: dict[int, asyncio.Lock] = {}
        self._stops: dict[int, int] = {}
        self._holders: dict[int, str] = {}
        """Board -> the tab that holds it through this service."""
        self._leases: dict[int, int] = {}
        self.stats = CommandStats()

    def describe(self) -> dict[str, Any]:
        """What the page needs to know (sent in its welcome)."""
        return {
            "enabled": [format_board(b) for b in sorted(self.enabled)],
            "lease_ms": self.lease_ms,
            "renew_ms": int(RENEW_S * 1000),
        }

    def holder(self, board: int) -> str | None:
        return self._holders.get(board)

    # --- entry points ------------------------------------------------------------------------------------
    async def handle(self, tab: str, board_key: str, name: str, args: Mapping[str, Any]) -> dict[str, Any]:
        """Apply one command of ``tab``; returns the reply (``ok`` and ``applied``/``readback``, or
        ``error`` with ``code``, ``message`` and ``register``). Never raises for a refused command."""
        self.stats.received += 1
        try:
            if name == STOP_ALL:
                return await self._stop_all()
            board = self._board(board_key)
            payload = json.dumps(dict(args)).encode()
            if name == STOP:
                return await self._stop(board)
            if name == CLEAR_FAULTS:
                if set(args) - {"id"}:
                    raise CommandError("BAD_PAYLOAD", f"{CLEAR_FAULTS} takes no arguments")
                return await self._apply(tab, board, name, {"CLEAR_FAULTS": 255.0}, self.lease_ms)
            command = parse_command(board, name, payload, self.max_lease_ms)
            lease_ms = command.lease_ms if "lease_ms" in args and command.lease_ms else self.lease_ms
            return await self._apply(tab, board, name, command.writes, lease_ms)
        except CommandError as exc:
            return self._refused(exc)

    async def renew(self, tab: str) -> list[int]:
        """Renew every lease ``tab`` holds; returns the boards renewed."""
        renewed = []
        for board, holder in list(self._holders.items()):
            if holder != tab:
                continue
            try:
                await self._claim(tab, board, self._leases.get(board, self.lease_ms))
            except CommandError as exc:
                log.info("tab %s lost board %s: %s", tab, format_board(board), exc)
                continue
            renewed.append(board)
        return renewed

    async def close(self) -> None:
        """The server stops: every board a tab holds is released and put idle."""
        for board in list(self._holders):
            await self._release(board)
            try:
                await self._client.write(board, {"MODE": float(Mode.IDLE)})
            except Exception as exc:
                log.warning("could not stop board %s at exit: %s", format_board(board), exc)

    # --- internals ---------------------------------------------------------------------------------------
    def _board(self, key: str) -> int:
        try:
            board = parse_board(key)
        except TopicError as exc:
            raise CommandError(BAD_VALUE, str(exc)) from None
        if board not in self.known:
            raise CommandError(NO_SUCH_BOARD, f"no board {format_board(board)} here")
        if board not in self.enabled:
            raise CommandError(
                COMMANDS_DISABLED,
                f"commands are disabled for board {format_board(board)}; start the dashboard with "
                f"--enable-commands {format_board(board)}",
            )
        return board

    def _lock(self, board: int) -> asyncio.Lock:
        lock = self._locks.get(board)
        if lock is None:
            lock = self._locks[board] = asyncio.Lock()
        return lock

    async def _apply(
        self, tab: str, board: int, name: str, writes: Mapping[str, float], lease_ms: int
    ) -> dict[str, Any]:
        generation = self._stops.get(board, 0)
        async with self._lock(board):
            if self._stops.get(board, 0) != generation:
                raise CommandError("CANCELLED", "cancelled by a stop")
            await self._claim(tab, board, lease_ms)  # held first: a board another owner holds is not written
            readback: dict[str, float | int] = {}
            if name != RENEW and writes:
                try:
                    await self._client.write(board, dict(writes))
                    readback = await self._client.read(board, [READ_BACK.get(r, r) for r in writes])
                except CommandError:
                    raise
                except Exception as exc:
                    raise _board_error(exc) from None
            if self._stops.get(board, 0) != generation:
                # a stop came while this command was on the wire and may have landed first: stop again
                await self._stop(board)
                raise CommandError(
                    "CANCELLED", "a stop came while the command was applied; the board is idle"
                )
        self.stats.applied += 1
        return {
            "ok": True,
            "board": format_board(board),
            "command": name,
            "applied": dict(writes),
            "readback": readback,
            "lease_ms": lease_ms,
        }

    async def _claim(self, tab: str, board: int, lease_ms: int) -> None:
        owner = OWNER_PREFIX + tab
        try:
            await self._client.claim([board], owner, lease_s=lease_ms / 1000.0, on_lapse=self._lapsed)
        except BoardHeld as exc:
            raise CommandError(
                BOARD_HELD, f"board {format_board(board)} is held by {exc.holder}; it was not changed"
            ) from None
        except Exception as exc:
            raise _board_error(exc) from None
        self._holders[board] = tab
        self._leases[board] = lease_ms
        self._notify(board, {"lease": "held", "holder": tab, "lease_ms": lease_ms})

    async def _lapsed(self, claim: Claim) -> None:
        """A tab stopped renewing (closed, or cut off longer than its lease): the board goes idle."""
        board = claim.board
        if self._holders.get(board) == claim.owner.removeprefix(OWNER_PREFIX):
            self._holders.pop(board, None)
        self._notify(board, {"lease": "lapsed", "holder": None})
        try:
            await self._client.write(board, {"MODE": float(Mode.IDLE)})
        except Exception as exc:
            log.warning("board %s: idle after the lapsed lease failed: %s", format_board(board), exc)

    async def _release(self, board: int) -> None:
        tab = self._holders.pop(board, None)
        if tab is not None:
            await self._client.release([board], OWNER_PREFIX + tab)
            self._notify(board, {"lease": "released", "holder": None})

    async def _stop(self, board: int) -> dict[str, Any]:
        self._stops[board] = self._stops.get(board, 0) + 1
        await self._release(board)
        try:
            await self._client.write(board, {"MODE": float(Mode.IDLE)})
            readback = await self._client.read(board, ["MODE"])
        except Exception as exc:
            raise _board_error(exc) from None
        self.stats.applied += 1
        return {
            "ok": True,
            "board": format_board(board),
            "command": STOP,
            "applied": {"MODE": float(Mode.IDLE)},
            "readback": readback,
        }

    async def _stop_all(self) -> dict[str, Any]:
        results = {}
        for board in sorted(self.enabled):
            try:
                results[format_board(board)] = await self._stop(board)
            except CommandError as exc:
                results[format_board(board)] = self._refused(exc)
        ok = all(r.get("ok") for r in results.values())
        return {"ok": ok, "command": STOP_ALL, "boards": results}

    def _refused(self, exc: CommandError) -> dict[str, Any]:
        self.stats.rejected += 1
        self.stats.by_code[exc.code] = self.stats.by_code.get(exc.code, 0) + 1
        return {"ok": False, "error": exc.as_reply()}

    def _notify(self, board: int, facts: dict[str, Any]) -> None:
        if self._on_state is not None:
            self._on_state(board, facts)


def _board_error(exc: Exception) -> CommandError:
    """A board's refusal (``DeviceError``: its code name and register) or a link failure, as a reply."""
    code = getattr(exc, "code_name", None)
    if isinstance(code, str):
        return CommandError(code, str(exc), getattr(exc, "register", None))
    number = getattr(exc, "code", None)
    if isinstance(number, int) and number in ErrorCode._value2member_map_:
        return CommandError(ErrorCode(number).name, str(exc), getattr(exc, "register", None))
    return CommandError(LINK_ERROR, f"{type(exc).__name__}: {exc}")
