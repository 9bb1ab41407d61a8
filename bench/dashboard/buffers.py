"""The last N seconds of one board, in memory: samples, gaps and the link's health (pure, no clock, no I/O).

Samples are rows of a float64 array (columns: :mod:`bench.dashboard.decimate`) held in tick order, so a
tick range is two binary searches and a decimation one numpy pass. The array is twice the capacity; when
it is full the newest half is moved to the front (amortised O(1) per sample, and the live rows always one
contiguous slice). Rows are addressed by a logical index that never goes back, so a websocket connection
remembers where it is with one integer.

**One timeline per board.** A board's device ticks start again when its device restarts (an emulator killed
and started again, a board power-cycled, another campaign column). The buffer keeps the history and places
the new ticks after the old ones: rows hold *timeline ticks*, a device tick plus the offset of its
:class:`Segment`. The first segment's offset is 0, so until a restart the timeline is the device's own
ticks; a restart starts a segment whose first tick lies after the last one by the wall time the board was
silent (from the samples' host receive times), and that stretch is an ``outage`` gap, drawn and counted.
A link that went down and came back without a restart (the device kept counting) is an ``outage`` gap of
exactly the ticks it missed, once the source has said so (:meth:`BoardBuffer.link_down`). Pages label the
axis with each segment's device seconds.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field, replace
from typing import Final

import numpy as np

from bench.dashboard.decimate import COLUMNS, RX, TICK
from protocol.constants import TICK_PERIOD_S

GAP_LINK: Final = "link"
"""Samples the serial link or the device lost (the run database's gaps table holds them too)."""
GAP_DROPPED: Final = "dropped"
"""Samples that arrived but a full consumer queue dropped (in the gaps table too)."""
GAP_UNRECORDED: Final = "unrecorded"
"""Samples this host never recorded: the dashboard server was not running, or MQTT (QoS 0) lost them."""
GAP_OUTAGE: Final = "outage"
"""Ticks while the link to the board was down (unplugged, emulator stopped) or the device restarted: the
board streamed nothing that reached this host."""
GAP_KINDS: Final = (GAP_LINK, GAP_DROPPED, GAP_UNRECORDED, GAP_OUTAGE)

GAPS_KEPT: Final = 1000
"""Gaps remembered per board (older ones scroll out with their samples anyway)."""
SEGMENTS_KEPT: Final = 64
"""Timeline segments remembered per board (a restart a minute for an hour is far fewer)."""


@dataclass(frozen=True, slots=True)
class GapEntry:
    """Timeline ticks ``first_tick..last_tick`` (inclusive) hold no sample: ``lost_samples`` samples, for
    ``kind``."""

    index: int
    first_tick: int
    last_tick: int
    lost_samples: int
    kind: str

    def wire(self) -> list[object]:
        return [self.first_tick, self.last_tick, self.lost_samples, self.kind]


@dataclass(frozen=True, slots=True)
class Segment:
    """From timeline tick ``first_tick`` on, timeline tick = device tick + ``offset``; ``session`` names the
    source's recording the samples went to (the run of a run database, 0 without one)."""

    first_tick: int
    offset: int
    session: int

    def wire(self) -> list[int]:
        return [self.first_tick, self.offset]


@dataclass(slots=True)
class Health:
    """What the link did for one board, cumulative since the server started."""

    samples: int = 0
    link_lost: int = 0
    dropped: int = 0
    unrecorded: int = 0
    outage_lost: int = 0
    outages: int = 0
    restarts: int = 0
    gaps: int = 0

    def as_dict(self) -> dict[str, int]:
        return {
            "samples": self.samples,
            "link_lost": self.link_lost,
            "dropped": self.dropped,
            "unrecorded": self.unrecorded,
            "outage_lost": self.outage_lost,
            "outages": self.outages,
            "restarts": self.restarts,
            "gaps": self.gaps,
        }


@dataclass
class BoardBuffer:
    """One board's recent samples (at most ``capacity`` rows) and gaps, on its timeline (module doc)."""

    capacity: int
    tick_s: float = TICK_PERIOD_S
    rows: np.ndarray = field(init=False)
    start: int = field(init=False, default=0)
    end: int = field(init=False, default=0)
    offset: int = field(init=False, default=0)
    """Logical index of ``rows[0]``."""
    first_recorded_tick: int | None = field(init=False, default=None)
    """The first timeline tick this server holds of the board (kept when it scrolls out)."""
    segments: collections.deque[Segment] = field(init=False)
    _step: int = field(init=False, default=0)
    """The smallest tick step seen (0 before two samples)."""
    _last_device_tick: int | None = field(init=False, default=None)
    _outage_pending: bool = field(init=False, default=False)
    first_rx_s: float = field(init=False, default=math.nan)
    anchored: bool = field(init=False, default=False)
    """Set once a page was sent this board: from then on the timeline is fixed (:meth:`anchor` refuses)."""
    last_rx_s: float = field(init=False, default=-math.inf)
    gaps: collections.deque[GapEntry] = field(init=False)
    gap_count: int = field(init=False, default=0)
    health: Health = field(init=False, default_factory=Health)
    extra: dict[str, object] = field(init=False, default_factory=dict)
    """Facts a source adds (MQTT state, the lease holder, registers read...), sent with the board's state;
    change them with :meth:`add_facts`."""
    extra_version: int = field(init=False, default=0)
    state_cache: tuple[object, dict[str, object]] | None = field(init=False, default=None)
    """The page's state of the board as last built (bench.dashboard.protocol), with what it was built from."""

    def __post_init__(self) -> None:
        if self.capacity < 2:
            raise ValueError(f"buffer capacity must be at least 2 samples, got {self.capacity}")
        self.rows = np.zeros((2 * self.capacity, COLUMNS), dtype=np.float64)
        self.gaps = collections.deque(maxlen=GAPS_KEPT)
        self.segments = collections.deque(maxlen=SEGMENTS_KEPT)

    # --- producer ---------------------------------------------------------------------------------------
    @property
    def timeline_offset(self) -> int:
        """Timeline tick minus device tick for the current segment (0 before any sample)."""
        return self.segments[-1].offset if self.segments else 0

    def to_timeline(self, device_tick: int) -> int:
        return int(device_tick) + self.timeline_offset

    def add_facts(self, facts: dict[str, object]) -> None:
        self.extra.update(facts)
        self.extra_version += 1

    def link_down(self) -> None:
        """The source lost its link to the board: the ticks until its next sample are an outage."""
        self._outage_pending = True

    def append(self, row: tuple[float, ...], session: int = 0) -> bool:
        """Add one sample row (device tick first, host receive time second); returns True when it started a
        timeline segment after a restart of the device."""
        device = int(row[TICK])
        restarted = False
        last = self.last_tick
        if last is None or self._last_device_tick is None:
            if not self.segments:
                self.segments.append(Segment(device, 0, session))
            elif self.segments[-1].session != session:
                self.segments.append(Segment(device + self.timeline_offset, self.timeline_offset, session))
        elif device <= self._last_device_tick:
            restarted = True
            quiet_s = row[RX] - self.last_rx_s if math.isfinite(self.last_rx_s) else 0.0
            silent = max(1, round(quiet_s / self.tick_s))
            first = last + max(self.period_ticks, silent)
            self.segments.append(Segment(first, first - device, session))
            self.health.restarts += 1
            self._outage(last, first)
        else:
            tick = device + self.timeline_offset
            if self.segments[-1].session != session:
                self.segments.append(Segment(tick, self.timeline_offset, session))
            if self._outage_pending:
                self._outage(last, tick)
            elif self._step == 0 or tick - last < self._step:
                self._step = tick - last
        self._outage_pending = False
        self._last_device_tick = device
        tick = device + self.timeline_offset
        if self.first_recorded_tick is None:
            self.first_recorded_tick = tick
            self.first_rx_s = row[RX]
        if self.end == len(self.rows):
            keep = self.capacity
            self.rows[:keep] = self.rows[self.end - keep : self.end]
            self.offset += self.end - keep
            self.start, self.end = 0, keep
        self.rows[self.end] = row
        self.rows[self.end, TICK] = tick
        self.end += 1
        if self.end - self.start > self.capacity:
            self.start = self.end - self.capacity
        self.health.samples += 1
        self.last_rx_s = row[RX]
        return restarted

    def anchor(self, tick: int, device_tick: int, rx_s: float) -> bool:
        """Continue the timeline of a page that drew this board from an earlier server: its sample at
        timeline ``tick`` was the device's ``device_tick``, received at ``rx_s``. Until a page is sent this
        board, its timeline may be moved so that the device's ticks lie where that page has them (or, when
        the device restarted meanwhile, after them by the wall time between); returns whether it moved."""
        if self.anchored or not self.segments or self.first_recorded_tick is None:
            return False
        first = self.segments[0]
        first_device = first.first_tick - first.offset
        if first_device > device_tick:  # the same device counting on: its ticks where the page has them
            wanted = first_device + (tick - device_tick)
        else:  # it restarted after the page's sample: place it after, by the wall time in between
            known = math.isfinite(self.first_rx_s) and math.isfinite(rx_s)
            quiet = round((self.first_rx_s - rx_s) / self.tick_s) if known else 1
            wanted = tick + max(self.period_ticks, quiet)
        delta = wanted - first.first_tick
        if delta == 0 or wanted < 0:
            self.anchored = True
            return False
        self.rows[self.start : self.end, TICK] += delta
        self.segments = collections.deque(
            (Segment(s.first_tick + delta, s.offset + delta, s.session) for s in self.segments),
            maxlen=SEGMENTS_KEPT,
        )
        self.gaps = collections.deque(
            (replace(g, first_tick=g.first_tick + delta, last_tick=g.last_tick + delta) for g in self.gaps),
            maxlen=GAPS_KEPT,
        )
        self.first_recorded_tick += delta
        self.anchored = True
        return True

    def _outage(self, last: int, first: int) -> None:
        """Timeline ticks strictly between ``last`` and ``first`` had no sample: an outage."""
        period = self.period_ticks
        lost = (first - last) // period - 1
        if lost > 0:
            self.health.outages += 1
            self.add_gap(last + period, first - period, lost, GAP_OUTAGE)

    def add_gap(self, first_tick: int, last_tick: int, lost: int, kind: str) -> GapEntry:
        """A gap in timeline ticks."""
        if kind not in GAP_KINDS:
            raise ValueError(f"gap kind must be one of {', '.join(GAP_KINDS)}, got {kind!r}")
        entry = GapEntry(self.gap_count, int(first_tick), int(last_tick), int(lost), kind)
        self.gaps.append(entry)
        self.gap_count += 1
        self.health.gaps += 1
        if kind == GAP_LINK:
            self.health.link_lost += lost
        elif kind == GAP_DROPPED:
            self.health.dropped += lost
        elif kind == GAP_OUTAGE:
            self.health.outage_lost += lost
        else:
            self.health.unrecorded += lost
        return entry

    # --- readers ----------------------------------------------------------------------------------------
    @property
    def period_ticks(self) -> int:
        """The telemetry period: the smallest tick step seen (1 until two samples came)."""
        return max(1, self._step)

    @property
    def live(self) -> np.ndarray:
        """The rows held, oldest first (a view: copy what you keep beyond the hub's lock)."""
        return self.rows[self.start : self.end]

    @property
    def total(self) -> int:
        """Logical index one past the newest row."""
        return self.offset + self.end

    @property
    def first_index(self) -> int:
        """Logical index of the oldest row held."""
        return self.offset + self.start

    @property
    def first_tick(self) -> int | None:
        return None if self.end == self.start else int(self.rows[self.start, TICK])

    @property
    def last_tick(self) -> int | None:
        return None if self.end == self.start else int(self.rows[self.end - 1, TICK])

    @property
    def last_row(self) -> np.ndarray | None:
        return None if self.end == self.start else self.rows[self.end - 1]

    def index_after_tick(self, tick: int) -> int:
        """Logical index of the first row held with a tick greater than ``tick``."""
        live = self.live
        return self.first_index + int(np.searchsorted(live[:, TICK], tick, side="right"))

    def index_at_or_after_tick(self, tick: int) -> int:
        live = self.live
        return self.first_index + int(np.searchsorted(live[:, TICK], tick, side="left"))

    def rows_from(self, index: int) -> np.ndarray:
        """Rows from logical ``index`` (clamped to what is held) to the newest."""
        at = max(index, self.first_index) - self.offset
        return self.rows[at : self.end]

    def rows_between(self, first_tick: int, end_tick: int) -> np.ndarray:
        """Rows with ``first_tick <= tick < end_tick`` (a view)."""
        live = self.live
        ticks = live[:, TICK]
        lo = int(np.searchsorted(ticks, first_tick, side="left"))
        hi = int(np.searchsorted(ticks, end_tick, side="left"))
        return live[lo:hi]

    def gaps_from(self, index: int) -> list[GapEntry]:
        """Gaps with an index of at least ``index``, oldest first."""
        return [gap for gap in self.gaps if gap.index >= index]

    def segments_between(self, first_tick: int, end_tick: int) -> list[tuple[Segment, int, int]]:
        """The segments overlapping timeline ticks ``first_tick..end_tick - 1``, each with the part of the
        range inside it (first, end)."""
        out = []
        known = list(self.segments)
        for i, segment in enumerate(known):
            seg_end = known[i + 1].first_tick if i + 1 < len(known) else math.inf
            lo, hi = max(first_tick, segment.first_tick), min(end_tick, seg_end)
            if lo < hi:
                out.append((segment, int(lo), int(hi)))
        return out
