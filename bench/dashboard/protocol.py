"""The websocket protocol between the dashboard server and its page (JSON text messages; pure, no I/O).

Page to server:

- ``{"type": "hello", "tab": ID, "epoch": E | null, "view": {"window_s": 30, "width_px": 400},
  "cursors": {KEY: {"tick": T, "segment": S}}}``, first on every connection. ``cursors`` names, per board,
  the last sample the page drew (its device tick: a board's sequence number within a segment) and the
  server ``epoch`` it came from; empty on a fresh page.
- ``{"type": "view", "window_s": W, "width_px": P}``: the plots changed size; the page starts over.
- ``{"type": "command", "id": N, "board": KEY, "command": NAME, "args": {...}}`` and ``{"type": "renew"}``
  (:mod:`bench.dashboard.commands`).
- ``{"type": "ack", "seq": N}`` after handling frame N, when its hello said ``"acks": true``: the server
  keeps at most two frames unacknowledged, so a page that cannot keep up gets fuller frames, not a queue
  (nothing is dropped: a frame carries everything since the previous one).

Server to page:

- ``welcome`` (once): the epoch, Ts, the bucket width, the frame period, what commands are enabled.
- ``frame`` every :data:`FRAME_S`: per board its new *buckets* (min/max decimation to the page's pixel
  columns, :mod:`bench.dashboard.decimate`; only the buckets completed since the last frame), its *raw*
  samples since the last frame (the live edge, drawn at full resolution, each with the host's receive time
  so the page can report tick-to-screen latency), new gaps and its state. A board's first frame on a
  connection says ``reset`` when the page must drop what it holds for it (a fresh page, a new segment).
- ``fill``: buckets of a range older than the server's buffer, read from the run database.
- ``reply`` to a command, ``error`` for a message the server could not use.

Resume: after a reconnect the page's hello carries its cursors. Same epoch and segment: the server sends
every bucket from the one holding the cursor on (from its buffer, or from the store for what scrolled out
of it), so no sample the host recorded is missing from the plot. Another epoch (the server restarted): the
samples between the cursor and the first one this server recorded were never recorded by it; the frame
carries them as an ``unrecorded`` gap, which the page draws and counts. Where the store cannot fill a range
older than the buffer, the range is an ``unavailable`` gap, drawn and counted the same way.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from bench.dashboard.buffers import GAP_UNRECORDED, BoardBuffer
from bench.dashboard.decimate import RX, TICK, bucket_ticks_for, buckets
from bench.dashboard.hub import STALE_S, DashboardHub
from bench.mqtt.sink import mode_name
from protocol.constants import FaultBit

FRAME_S: Final = 0.05
"""One frame per board set every 50 ms (20 per second), whatever the telemetry rate."""

MAX_MESSAGE_BYTES: Final = 65_536
"""Largest message the server reads from a page."""

MAX_CURSORS: Final = 256
WINDOW_S_RANGE: Final = (1.0, 3600.0)
WIDTH_PX_RANGE: Final = (50, 4000)
DEFAULT_WINDOW_S: Final = 30.0
DEFAULT_WIDTH_PX: Final = 400

RAW_PER_FRAME: Final = 2000
"""Raw samples sent per board and frame at most (lockstep campaigns stream far faster than 100 Hz); older
ones of the same frame are still in its buckets."""

GAP_UNAVAILABLE: Final = "unavailable"
"""Samples recorded on this host but no longer held by the server (beyond its buffer, no run database)."""

_TAB_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_ROUND_RAW: Final = 3


class ProtocolError(ValueError):
    """A page's message the server cannot use; the message says what is wrong."""


@dataclass(frozen=True, slots=True)
class View:
    window_s: float = DEFAULT_WINDOW_S
    width_px: int = DEFAULT_WIDTH_PX


@dataclass(frozen=True, slots=True)
class Cursor:
    tick: int
    segment: int


@dataclass(frozen=True, slots=True)
class Hello:
    tab: str
    epoch: str | None
    view: View
    cursors: Mapping[str, Cursor]
    acks: bool = False
    """The page acknowledges each frame (``{"type": "ack", "seq": N}``): at most :data:`FRAMES_IN_FLIGHT`
    go unacknowledged, so a page that falls behind gets fewer, fuller frames instead of a queue."""


@dataclass(frozen=True, slots=True)
class Ack:
    seq: int


@dataclass(frozen=True, slots=True)
class CommandRequest:
    id: int | str | None
    board: str
    command: str
    args: Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class Renew:
    pass


ClientMessage = Hello | View | CommandRequest | Renew | Ack

FRAMES_IN_FLIGHT: Final = 2
"""Frames sent and not yet acknowledged by a page that asked for flow control."""


def parse_message(text: str | bytes) -> ClientMessage:
    """One message from a page, checked (raises :class:`ProtocolError`)."""
    if len(text) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message of {len(text)} bytes; at most {MAX_MESSAGE_BYTES}")
    try:
        body = json.loads(text)
    except ValueError as exc:
        raise ProtocolError(f"not JSON: {exc}") from None
    except RecursionError:  # nested deeper than the parser goes: no message of this protocol is
        raise ProtocolError("JSON nested too deep for a message of this protocol") from None
    if not isinstance(body, dict):
        raise ProtocolError("a message is a JSON object")
    kind = body.get("type")
    if kind == "hello":
        return _hello(body)
    if kind == "view":
        return _view(body)
    if kind == "command":
        return _command(body)
    if kind == "renew":
        return Renew()
    if kind == "ack":
        seq = body.get("seq")
        if not _is_int(seq) or seq < 0:
            raise ProtocolError("an ack names the frame's seq (an integer >= 0)")
        return Ack(seq)
    raise ProtocolError(f"unknown message type {kind!r}; known: hello, view, command, renew, ack")


def _number(body: Mapping[str, Any], key: str, low: float, high: float) -> float:
    value = body.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProtocolError(f"{key} must be a number")
    if not low <= value <= high:
        raise ProtocolError(f"{key} must be within {low:g}..{high:g}, got {value:g}")
    return float(value)


def _view(body: Mapping[str, Any]) -> View:
    window = _number(body, "window_s", *WINDOW_S_RANGE)
    width = _number(body, "width_px", *WIDTH_PX_RANGE)
    return View(window, int(width))


def _hello(body: Mapping[str, Any]) -> Hello:
    tab = body.get("tab")
    if not isinstance(tab, str) or not _TAB_ID.match(tab):
        raise ProtocolError("tab must be 1..64 letters, digits, '-' or '_'")
    epoch = body.get("epoch")
    if epoch is not None and not isinstance(epoch, str):
        raise ProtocolError("epoch must be a string or null")
    view_body = body.get("view", {})
    if not isinstance(view_body, dict):
        raise ProtocolError("view must be an object")
    view = _view(view_body) if view_body else View()
    raw = body.get("cursors", {})
    if not isinstance(raw, dict) or len(raw) > MAX_CURSORS:
        raise ProtocolError(f"cursors must be an object of at most {MAX_CURSORS} boards")
    cursors: dict[str, Cursor] = {}
    for key, cursor in raw.items():
        if not isinstance(cursor, dict):
            raise ProtocolError(f"cursor of {key!r} must be an object")
        tick, segment = cursor.get("tick"), cursor.get("segment")
        if not _is_int(tick) or not _is_int(segment) or tick < 0 or segment < 0:
            raise ProtocolError(f"cursor of {key!r} needs integer tick and segment >= 0")
        cursors[str(key)] = Cursor(tick, segment)
    acks = body.get("acks", False)
    if not isinstance(acks, bool):
        raise ProtocolError("acks must be true or false")
    return Hello(tab, epoch, view, cursors, acks)


def _command(body: Mapping[str, Any]) -> CommandRequest:
    ident = body.get("id")
    if ident is not None and (isinstance(ident, bool) or not isinstance(ident, int | str)):
        raise ProtocolError("id must be a string or an integer")
    board, command, args = body.get("board"), body.get("command"), body.get("args", {})
    if not isinstance(board, str) or not isinstance(command, str):
        raise ProtocolError("a command names its board and command as strings")
    if not isinstance(args, dict):
        raise ProtocolError("args must be an object")
    return CommandRequest(ident, board, command, args)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class FillRequest:
    """Buckets ``first_k <= k < end_k`` of board ``key`` (segment ``segment``) to read from the store."""

    key: str
    segment: int
    first_k: int
    end_k: int


@dataclass(slots=True)
class _BoardCursor:
    segment: int
    next_k: int
    raw_next: int
    gap_next: int


@dataclass
class FrameBuilder:
    """One connection's view of the hub: what each board's next frame must carry (module doc)."""

    hub: DashboardHub
    view: View
    epoch: str | None = None
    cursors: Mapping[str, Cursor] = field(default_factory=dict)
    seq: int = 0
    event_next: int = 0
    _boards: dict[str, _BoardCursor] = field(default_factory=dict)
    bucket_ticks: int = field(init=False)
    window_ticks: int = field(init=False)

    def __post_init__(self) -> None:
        self.window_ticks = max(1, round(self.view.window_s / self.hub.tick_s))
        self.bucket_ticks = bucket_ticks_for(self.window_ticks, self.view.width_px)
        events, count = self.hub.events_from(0)
        self.event_next = max(0, count - len(events))

    def set_view(self, view: View) -> None:
        """The page starts over with another window or width."""
        self.view = view
        self.window_ticks = max(1, round(view.window_s / self.hub.tick_s))
        self.bucket_ticks = bucket_ticks_for(self.window_ticks, view.width_px)
        self._boards.clear()
        self.cursors = {}

    def welcome(self, **extra: Any) -> dict[str, Any]:
        return {
            "type": "welcome",
            "epoch": self.hub.epoch,
            "tick_s": self.hub.tick_s,
            "bucket_ticks": self.bucket_ticks,
            "window_s": self.view.window_s,
            "width_px": self.view.width_px,
            "frame_ms": FRAME_S * 1000,
            "stale_s": STALE_S,
            "buffer_s": self.hub.buffer_s,
            "title": self.hub.title,
            **extra,
        }

    def frame(self) -> tuple[dict[str, Any], list[FillRequest]]:
        """The next frame, and the store reads it needs (sent after it as ``fill`` messages)."""
        fills: list[FillRequest] = []
        boards: dict[str, Any] = {}
        now = self.hub.now()
        with self.hub.locked() as hub_boards:
            for key, buffer in hub_boards.items():
                if buffer.last_tick is None:
                    continue
                boards[key] = self._board(key, buffer, now, fills)
        events, self.event_next = self.hub.events_from(self.event_next)
        self.seq += 1
        message: dict[str, Any] = {
            "type": "frame",
            "seq": self.seq,
            "time_ms": round(now * 1000.0, 1),
            "bucket_ticks": self.bucket_ticks,
            "boards": boards,
            "status": self.hub.status,
        }
        if events:
            message["events"] = events
        return message, fills

    # --- one board ---------------------------------------------------------------------------------------
    def _board(self, key: str, buffer: BoardBuffer, now: float, fills: list[FillRequest]) -> dict[str, Any]:
        out: dict[str, Any] = {"segment": buffer.segment}
        cursor = self._boards.get(key)
        if cursor is None or cursor.segment != buffer.segment:
            cursor = self._start(key, buffer, out, fills)
            self._boards[key] = cursor
        bt = self.bucket_ticks
        last = buffer.last_tick
        assert last is not None
        current_k = last // bt
        if cursor.next_k < current_k:
            first_held = buffer.first_tick
            assert first_held is not None
            if cursor.next_k * bt < first_held and self._can_fill(buffer):
                # this connection fell further behind than the buffer holds: the store has the rest
                fills.append(FillRequest(key, buffer.segment, cursor.next_k, first_held // bt + 1))
                cursor.next_k = first_held // bt + 1
            new = buckets(buffer.live, bt, cursor.next_k, current_k)
            if new:
                out["buckets"] = new
            cursor.next_k = current_k
        raw = buffer.rows_from(cursor.raw_next)
        if len(raw):
            out["raw"] = _raw_wire(raw[-RAW_PER_FRAME:])
        cursor.raw_next = buffer.total
        gaps = buffer.gaps_from(cursor.gap_next)
        if gaps:
            out.setdefault("gaps", []).extend(g.wire() for g in gaps)
        cursor.gap_next = buffer.gap_count
        out["state"] = _state(buffer, now)
        return out

    def _can_fill(self, buffer: BoardBuffer) -> bool:
        """The store can give what the buffer no longer holds: there is one, and samples did scroll out."""
        return (
            self.hub.backfill is not None
            and buffer.segment_first_tick is not None
            and buffer.first_tick is not None
            and buffer.first_tick > buffer.segment_first_tick
        )

    def _start(
        self, key: str, buffer: BoardBuffer, out: dict[str, Any], fills: list[FillRequest]
    ) -> _BoardCursor:
        """A board's first frame on this connection: fresh, or resumed from the page's cursor."""
        bt = self.bucket_ticks
        last, first_held = buffer.last_tick, buffer.first_tick
        assert last is not None and first_held is not None
        current_k = last // bt
        window_k = max(0, (last - self.window_ticks) // bt)
        period = buffer.period_ticks
        cursor = self.cursors.get(key)
        self.cursors = {k: v for k, v in self.cursors.items() if k != key}  # used once
        gap_next = 0
        resume: int | None = None  # the page's last tick, when it resumes
        if cursor is not None and self.epoch == self.hub.epoch and cursor.segment == buffer.segment:
            if cursor.tick <= last:
                resume = cursor.tick
        elif cursor is not None and self.epoch != self.hub.epoch:
            first_recorded = buffer.segment_first_tick
            if first_recorded is not None and cursor.tick < last:
                resume = cursor.tick
                if first_recorded > cursor.tick + period:
                    lost = (first_recorded - cursor.tick) // period - 1
                    out["gaps"] = [[cursor.tick + period, first_recorded - period, lost, GAP_UNRECORDED]]
        if resume is None:
            out["reset"] = True
            next_k = window_k
            raw_next = buffer.index_at_or_after_tick(current_k * bt)
        else:
            next_k = max(window_k, resume // bt)
            if self.epoch != self.hub.epoch:
                next_k = max(next_k, resume // bt + 1)  # this server has nothing of the page's last bucket
            raw_next = buffer.index_at_or_after_tick(max(resume + 1, current_k * bt))
            gap_next = next((g.index for g in buffer.gaps if g.first_tick > resume), buffer.gap_count)
        if next_k * bt < first_held:
            if self._can_fill(buffer):
                end_k = min(current_k, first_held // bt + 1)
                if end_k > next_k:
                    fills.append(FillRequest(key, buffer.segment, next_k, end_k))
                next_k = max(next_k, end_k)
            elif resume is not None and self.epoch == self.hub.epoch and first_held > resume + period:
                lost = (first_held - resume) // period - 1
                out.setdefault("gaps", []).append(
                    [resume + period, first_held - period, lost, GAP_UNAVAILABLE]
                )
        return _BoardCursor(buffer.segment, next_k, raw_next, gap_next)


def _raw_wire(rows: np.ndarray) -> list[list[float]]:
    wire = np.round(rows, _ROUND_RAW)
    wire[:, RX] = np.round(rows[:, RX] * 1000.0, 1)
    wire[:, TICK] = rows[:, TICK]
    return wire.tolist()  # type: ignore[no-any-return]


def _state(buffer: BoardBuffer, now: float) -> dict[str, Any]:
    row = buffer.last_row
    assert row is not None
    age = now - buffer.last_rx_s
    mode = int(row[6])
    state: dict[str, Any] = {
        "tick": int(row[TICK]),
        "mode": mode_name(mode),
        "mode_code": mode,
        "position_mm": round(float(row[2]), 3),
        "force_n": round(float(row[3]), 3),
        "pwm": int(row[4]),
        "setpoint": round(float(row[5]), 3),
        "status": int(row[7]),
        "faults": int(row[8]),
        "fault_names": [f.name for f in FaultBit if f & int(row[8])],
        "age_s": round(age, 3),
        "stale": age > STALE_S,
        "period_ticks": buffer.period_ticks,
        **buffer.health.as_dict(),
    }
    state.update(buffer.extra)
    return state
