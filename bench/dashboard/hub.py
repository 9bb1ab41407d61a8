"""The dashboard's state: every board's recent samples, gaps and facts, fed by a source, read by the pages.

:meth:`DashboardHub.on_record` is a subscriber of the record stream (:mod:`bench.recording`), exactly as the
MQTT view's ``MqttSink.on_record``: the recorder calls it after the store has the record, and it only
copies the record into a board's buffer under a lock (a few microseconds), so nothing in control or logging
waits on the dashboard. The MQTT source feeds :meth:`add_sample` / :meth:`add_gap` the same way. Pages read
the hub from the server's event loop (:mod:`bench.dashboard.protocol`), under the same lock.
"""

from __future__ import annotations

import collections
import math
import operator
import secrets
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Final, Protocol

from bench.dashboard.buffers import GAP_DROPPED, GAP_LINK, GAP_UNRECORDED, BoardBuffer
from bench.dashboard.decimate import FAULTS, LIVE_FIELDS, MODE
from bench.mqtt.topics import format_board
from bench.records import SAMPLE_FIELDS, Gap, Record, RunEvent, TelemetrySample
from protocol.constants import TICK_PERIOD_S

_live_values: Final = operator.itemgetter(*(SAMPLE_FIELDS.index(f) for f in LIVE_FIELDS))
"""A sample's live fields (bench.dashboard.decimate.RAW_COLUMNS after the tick and receive time)."""

DEFAULT_BUFFER_S: Final = 120.0
"""Seconds of samples kept in memory per board (older ones come from the run database, when there is one)."""

MAX_BOARDS: Final = 64
"""Boards the hub keeps at most (16 fit the page's grid comfortably); samples of further boards are counted
and dropped, so an MQTT lab with many benches cannot grow the server without bound."""

EVENTS_KEPT: Final = 50
"""Recent campaign and run events kept for pages that connect later."""

STALE_S: Final = 1.0
"""A board with no sample for this long (host time) is shown greyed as stale."""


class Backfill(Protocol):
    """Where a page's missed buckets older than the buffer come from: the run database of the session."""

    def buckets(
        self, key: str, bucket_ticks: int, parts: list[tuple[int, int, int, int]]
    ) -> list[list[float]]:
        """Buckets of ``key``'s samples in ``parts``: (session, timeline offset, first timeline tick, end
        timeline tick) of each timeline segment the range crosses (called in a worker thread)."""
        ...


def board_key(board: int, bench: str | None = None) -> str:
    """A tile's key: ``0x10`` for a board of this host, ``lab-a/0x10`` for one seen on MQTT."""
    return format_board(board) if bench is None else f"{bench}/{format_board(board)}"


@dataclass(frozen=True, slots=True)
class EventEntry:
    index: int
    body: dict[str, Any]


class DashboardHub:
    """Boards by key, in the order they first appeared; thread-safe (see the module doc)."""

    def __init__(
        self,
        *,
        buffer_s: float = DEFAULT_BUFFER_S,
        tick_s: float = TICK_PERIOD_S,
        backfill: Backfill | None = None,
        clock: Callable[[], float] = time.time,
        title: str = "pneumo-bench",
    ) -> None:
        if not buffer_s > 0:
            raise ValueError(f"buffer must be a positive number of seconds, got {buffer_s!r}")
        self.buffer_s = float(buffer_s)
        self.tick_s = float(tick_s)
        self.capacity = max(2, math.ceil(buffer_s / tick_s))
        self.backfill = backfill
        self.epoch = secrets.token_hex(8)
        """Names this server's life: a page that saw another epoch knows the server restarted."""
        self.title = title
        self.status: dict[str, Any] = {}
        """What the source says about itself (shown in the page's header)."""
        self.link: dict[str, Any] = {"state": "up"}
        """The source's link to its boards: ``state`` up or down, and while down since when (``since``, Unix
        s), why (``error``), the reconnect ``attempt`` and when the next one is due (``retry_at``)."""
        self.session = 0
        """The source's current recording (a run id of its run database): samples carry it into their
        timeline segment, so a page's missed range is read from the run that holds it."""
        self.panel: Any = None
        """A campaign's progress (:class:`bench.dashboard.campaign.CampaignPanel`), when one runs here."""
        self._clock = clock
        self._lock = threading.Lock()
        self._boards: dict[str, BoardBuffer] = {}
        self._events: collections.deque[EventEntry] = collections.deque(maxlen=EVENTS_KEPT)
        self._event_count = 0
        self.refused_boards = 0
        self.records = 0

    # --- producer side (any thread, never waits on a page) -----------------------------------------------
    def on_record(self, record: Record) -> None:
        """The record stream's callback (samples, lone gaps and events of this host's boards)."""
        if isinstance(record, TelemetrySample):
            self.add_sample(format_board(record.board), record, self._clock())
        elif isinstance(record, Gap):
            self.add_gap(
                format_board(record.board),
                record.first_tick,
                record.last_tick,
                record.link_lost,
                record.dropped,
            )
        elif isinstance(record, RunEvent):
            self.add_event(_event_body(record))

    def add_sample(self, key: str, sample: TelemetrySample, rx_s: float) -> None:
        """One sample of board ``key``, received by this host at ``rx_s`` (Unix time); the gap it carries
        (``sample.gap``) is recorded first."""
        row = (sample.tick, rx_s, *_live_values(sample))
        gap = sample.gap
        with self._lock:
            self.records += 1
            buffer = self._board(key)
            if buffer is None:
                return
            if gap is not None:
                self._gap(buffer, gap.first_tick, gap.last_tick, gap.link_lost, gap.dropped)
            buffer.append(row, self.session)

    def add_gap(self, key: str, first_tick: int, last_tick: int, link_lost: int, dropped: int = 0) -> None:
        """A gap no sample carries (a run's window ended without its last samples); device ticks."""
        with self._lock:
            buffer = self._board(key)
            if buffer is not None:
                self._gap(buffer, first_tick, last_tick, link_lost, dropped)

    def add_unrecorded(self, key: str, first_tick: int, last_tick: int, lost: int) -> None:
        """Samples this host never received (MQTT lost them), device ticks: drawn as a gap and counted."""
        with self._lock:
            buffer = self._board(key)
            if buffer is not None and lost > 0:
                buffer.add_gap(
                    buffer.to_timeline(first_tick), buffer.to_timeline(last_tick), lost, GAP_UNRECORDED
                )

    def link_down(
        self, error: str, *, attempt: int = 0, retry_at: float | None = None, outage: bool = True
    ) -> None:
        """The source lost its boards (the link went away, or a reconnect failed): pages say why and when
        the next attempt is. ``outage``: every board's next sample ends an outage (a source that counts
        what it missed itself, as MQTT's batch numbers do, says False)."""
        with self._lock:
            if self.link.get("state") != "down":
                self.link = {
                    "state": "down",
                    "since": self._clock(),
                    "outages": self.link.get("outages", 0) + 1,
                }
                if outage:
                    for buffer in self._boards.values():
                        buffer.link_down()
            self.link = {**self.link, "error": error, "attempt": attempt, "retry_at": retry_at}

    def link_up(self, session: int = 0) -> None:
        """The source has its boards again; ``session`` is the recording its samples now go to."""
        with self._lock:
            outages = self.link.get("outages", 0)
            down = self.link.get("since") if self.link.get("state") == "down" else None
            self.link = {"state": "up", "outages": outages, "up_since": self._clock()}
            if down is not None:
                self.link["last_outage_s"] = round(self._clock() - down, 3)
            self.session = session

    def add_event(self, body: Mapping[str, Any]) -> None:
        with self._lock:
            self._events.append(EventEntry(self._event_count, dict(body)))
            self._event_count += 1

    def set_extra(self, key: str, fields: Mapping[str, Any]) -> None:
        """Facts about board ``key`` that pages show beside its samples (lease holder, MQTT state...)."""
        with self._lock:
            buffer = self._board(key)
            if buffer is not None:
                buffer.add_facts(dict(fields))

    def _board(self, key: str) -> BoardBuffer | None:
        buffer = self._boards.get(key)
        if buffer is None:
            if len(self._boards) >= MAX_BOARDS:
                self.refused_boards += 1
                return None
            buffer = self._boards[key] = BoardBuffer(self.capacity, self.tick_s)
        return buffer

    @staticmethod
    def _gap(buffer: BoardBuffer, first: int, last: int, link_lost: int, dropped: int) -> None:
        """A gap in device ticks of the board's current segment."""
        first, last = buffer.to_timeline(first), buffer.to_timeline(last)
        if link_lost:
            buffer.add_gap(first, last, link_lost, GAP_LINK)
        if dropped:
            buffer.add_gap(first, last, dropped, GAP_DROPPED)

    # --- reader side -----------------------------------------------------------------------------------
    @contextmanager
    def locked(self) -> Iterator[dict[str, BoardBuffer]]:
        """The boards, held still: read them and return quickly (producers wait for the lock)."""
        with self._lock:
            yield self._boards

    def events_from(self, index: int) -> tuple[list[dict[str, Any]], int]:
        """Events with an index of at least ``index`` and the index to ask for next."""
        with self._lock:
            return [e.body for e in self._events if e.index >= index], self._event_count

    def now(self) -> float:
        return self._clock()

    def last_mode_and_faults(self, key: str) -> tuple[int | None, int | None]:
        """The MODE and FAULTS of board ``key``'s newest sample (None, None before one)."""
        with self._lock:
            buffer = self._boards.get(key)
            row = None if buffer is None else buffer.last_row
            return (None, None) if row is None else (int(row[MODE]), int(row[FAULTS]))

    def board_keys(self) -> list[str]:
        with self._lock:
            return list(self._boards)


def _event_body(event: RunEvent) -> dict[str, Any]:
    body = event._asdict()
    body["boards"] = [format_board(b) for b in event.boards]
    return body
