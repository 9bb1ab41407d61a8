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

- ``welcome`` (once): the epoch, Ts, the bucket width, the frame period, what commands are enabled, the
  record descriptor (:func:`bench.records.descriptor`) and the names of a raw row's and a bucket's columns
  (``raw_columns``, ``bucket_columns``: :mod:`bench.dashboard.decimate`), by which the page reads them.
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

import functools
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from bench.dashboard.buffers import GAP_UNRECORDED, BoardBuffer
from bench.dashboard.decimate import (
    BUCKET_FIELDS,
    COLUMN,
    FAULTS,
    LIVE_FIELDS,
    MODE,
    RAW_COLUMNS,
    RX,
    TICK,
    bucket_ticks_for,
    buckets,
)
from bench.dashboard.hub import STALE_S, DashboardHub
from bench.dashboard.meaning import welcome_tables
from bench.mqtt.sink import mode_name
from bench.records import FieldType, descriptor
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

STATE_EVERY: Final = 4
"""A board's whole state goes in every 4th frame (5 a second, as often as the page rewrites its words), and
whenever its faults, gaps or timeline change; the frames between carry :data:`LIVE_STATE`."""
LIVE_STATE: Final = ("tick", "device_tick", "rx_ms", "age_s", "stale", "mode_code", "samples")
"""What every frame carries of a board's state (the page's staleness and its cursor)."""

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
    """The last timeline tick the page drew of the board."""
    device_tick: int | None = None
    """That sample's device tick, and when the host received it (Unix s): a restarted server continues the
    page's timeline from them (:meth:`bench.dashboard.buffers.BoardBuffer.anchor`)."""
    rx_s: float | None = None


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
        tick, device, rx_ms = cursor.get("tick"), cursor.get("device_tick"), cursor.get("rx_ms")
        if not _is_int(tick) or tick < 0:
            raise ProtocolError(f"cursor of {key!r} needs an integer tick >= 0")
        if device is not None and (not _is_int(device) or device < 0):
            raise ProtocolError(f"cursor of {key!r}: device_tick must be an integer >= 0")
        if rx_ms is not None and (isinstance(rx_ms, bool) or not isinstance(rx_ms, int | float)):
            raise ProtocolError(f"cursor of {key!r}: rx_ms must be a number")
        if rx_ms is not None and not math.isfinite(rx_ms):
            raise ProtocolError(f"cursor of {key!r}: rx_ms must be finite")
        cursors[str(key)] = Cursor(tick, device, None if rx_ms is None else rx_ms / 1000.0)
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
    """Buckets ``first_k <= k < end_k`` of board ``key`` to read from the store: ``parts`` are the
    (session, timeline offset, first tick, end tick) of each timeline segment the range crosses."""

    key: str
    first_k: int
    end_k: int
    parts: tuple[tuple[int, int, int, int], ...]


@dataclass(slots=True)
class _BoardCursor:
    next_k: int
    raw_next: int
    gap_next: int
    segments_sent: int = 0
    faults: int = -1


@dataclass
class FrameBuilder:
    """One connection's view of the hub: what each board's next frame must carry (module doc)."""

    hub: DashboardHub
    view: View
    epoch: str | None = None
    cursors: Mapping[str, Cursor] = field(default_factory=dict)
    seq: int = 0
    event_next: int = 0
    panel_version: int = -1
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
            "time_ms": round(self.hub.now() * 1000.0, 1),
            "descriptor": descriptor(),
            "raw_columns": RAW_COLUMNS,
            "bucket_columns": BUCKET_FIELDS,
            **welcome_tables(),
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
            link = dict(self.hub.link)
        events, self.event_next = self.hub.events_from(self.event_next)
        self.seq += 1
        message: dict[str, Any] = {
            "type": "frame",
            "seq": self.seq,
            "time_ms": round(now * 1000.0, 1),
            "bucket_ticks": self.bucket_ticks,
            "boards": boards,
            "status": self.hub.status,
            "link": link,
        }
        if events:
            message["events"] = events
        panel = self.hub.panel
        if panel is not None and panel.version != self.panel_version:
            message["panel"], self.panel_version = panel.snapshot()
        return message, fills

    # --- one board ---------------------------------------------------------------------------------------
    def _board(self, key: str, buffer: BoardBuffer, now: float, fills: list[FillRequest]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        cursor = self._boards.get(key)
        if cursor is None:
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
                end_k = first_held // bt + 1
                fills.append(self._fill(key, buffer, cursor.next_k, end_k))
                cursor.next_k = end_k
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
        if len(buffer.segments) != cursor.segments_sent or "reset" in out:
            out["timeline"] = [s.wire() for s in buffer.segments]
            cursor.segments_sent = len(buffer.segments)
        state = _state(buffer, now)
        news = "reset" in out or "gaps" in out or "timeline" in out or state["faults"] != cursor.faults
        if news or self.seq % STATE_EVERY == 0:
            out["state"] = state
            cursor.faults = state["faults"]
        else:  # the page merges it into the last whole state: the words are redrawn 5 times a second
            out["state"] = {k: state[k] for k in LIVE_STATE}
        return out

    def _fill(self, key: str, buffer: BoardBuffer, first_k: int, end_k: int) -> FillRequest:
        bt = self.bucket_ticks
        parts = tuple(
            (segment.session, segment.offset, lo, hi)
            for segment, lo, hi in buffer.segments_between(first_k * bt, end_k * bt)
        )
        return FillRequest(key, first_k, end_k, parts)

    def _can_fill(self, buffer: BoardBuffer) -> bool:
        """The store can give what the buffer no longer holds: there is one, and samples did scroll out."""
        return (
            self.hub.backfill is not None
            and buffer.first_recorded_tick is not None
            and buffer.first_tick is not None
            and buffer.first_tick > buffer.first_recorded_tick
        )

    def _start(
        self, key: str, buffer: BoardBuffer, out: dict[str, Any], fills: list[FillRequest]
    ) -> _BoardCursor:
        """A board's first frame on this connection: fresh, or resumed from the page's cursor."""
        cursor = self.cursors.get(key)
        self.cursors = {k: v for k, v in self.cursors.items() if k != key}  # used once
        same_server = self.epoch == self.hub.epoch
        if cursor is not None and not same_server and cursor.device_tick is not None:
            # a page of an earlier server: this one continues its timeline, if no page has this board yet
            buffer.anchor(cursor.tick, cursor.device_tick, cursor.rx_s or math.nan)
        buffer.anchored = True
        bt = self.bucket_ticks
        last, first_held = buffer.last_tick, buffer.first_tick
        assert last is not None and first_held is not None
        current_k = last // bt
        window_k = max(0, (last - self.window_ticks) // bt)
        period = buffer.period_ticks
        gap_next = 0
        resume: int | None = None  # the page's last tick, when it resumes
        if cursor is not None and same_server:
            if cursor.tick <= last:
                resume = cursor.tick
        elif cursor is not None:
            first_recorded = buffer.first_recorded_tick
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
            if not same_server:
                next_k = max(next_k, resume // bt + 1)  # this server has nothing of the page's last bucket
            raw_next = buffer.index_at_or_after_tick(max(resume + 1, current_k * bt))
            gap_next = next((g.index for g in buffer.gaps if g.last_tick > resume), buffer.gap_count)
        if next_k * bt < first_held:
            if self._can_fill(buffer):
                end_k = min(current_k, first_held // bt + 1)
                if end_k > next_k:
                    fills.append(self._fill(key, buffer, next_k, end_k))
                next_k = max(next_k, end_k)
            elif resume is not None and same_server and first_held > resume + period:
                lost = (first_held - resume) // period - 1
                out.setdefault("gaps", []).append(
                    [resume + period, first_held - period, lost, GAP_UNAVAILABLE]
                )
        return _BoardCursor(next_k, raw_next, gap_next)


def _raw_wire(rows: np.ndarray) -> list[list[float]]:
    wire = np.round(rows, _ROUND_RAW)
    wire[:, RX] = np.round(rows[:, RX] * 1000.0, 1)
    wire[:, TICK] = rows[:, TICK]
    return wire.tolist()  # type: ignore[no-any-return]


def _rounded(value: float) -> float | None:
    return round(value, _ROUND_RAW) if math.isfinite(value) else None


_STATE_FIELDS: Final = tuple(
    (f.name, COLUMN[f.name], int if f.type is FieldType.INT else _rounded) for f in LIVE_FIELDS
)
"""A board's state holds its newest sample's live fields by name (``mode`` as its name, the code beside)."""


def _state(buffer: BoardBuffer, now: float) -> dict[str, Any]:
    """The board's state as the page shows it; built once per new sample or fact, whatever the pages."""
    key = (buffer.total, buffer.gap_count, buffer.extra_version)
    cached = buffer.state_cache
    if cached is None or cached[0] != key:
        row = buffer.last_row
        assert row is not None
        mode = int(row[MODE])
        faults = int(row[FAULTS])
        state: dict[str, Any] = {
            "tick": int(row[TICK]),
            "device_tick": int(row[TICK]) - buffer.timeline_offset,
            "rx_ms": round(buffer.last_rx_s * 1000.0, 1),
            **{name: convert(row[at]) for name, at, convert in _STATE_FIELDS},
            "mode": mode_name(mode),
            "mode_code": mode,
            "faults": faults,
            "fault_names": _fault_names(faults),
            "period_ticks": buffer.period_ticks,
            **buffer.health.as_dict(),
            **buffer.extra,
        }
        cached = buffer.state_cache = (key, state)
    age = now - buffer.last_rx_s
    return {**cached[1], "age_s": round(age, 3), "stale": age > STALE_S}


@functools.cache
def _fault_names(faults: int) -> list[str]:
    return [f.name for f in FaultBit if f & faults and f.name]
