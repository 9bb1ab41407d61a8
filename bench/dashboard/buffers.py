"""The last N seconds of one board, in memory: samples, gaps and the link's health (pure, no clock, no I/O).

Samples are rows of a float64 array (columns: :mod:`bench.dashboard.decimate`) held in tick order, so a
tick range is two binary searches and a decimation one numpy pass. The array is twice the capacity; when
it is full the newest half is moved to the front (amortised O(1) per sample, and the live rows always one
contiguous slice). Rows are addressed by a logical index that never goes back, so a websocket connection
remembers where it is with one integer.

A board's ticks only go forward within a *segment*; a tick at or before the last one (an emulator started
again, another campaign column, a bridge that restarted) starts a new segment and empties the buffer, and a
page that sees the new segment number starts the tile afresh.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from bench.dashboard.decimate import COLUMNS, TICK

GAP_LINK: Final = "link"
"""Samples the serial link or the device lost (the run database's gaps table holds them too)."""
GAP_DROPPED: Final = "dropped"
"""Samples that arrived but a full consumer queue dropped (in the gaps table too)."""
GAP_UNRECORDED: Final = "unrecorded"
"""Samples this host never recorded: the dashboard server was not running, or MQTT (QoS 0) lost them."""
GAP_KINDS: Final = (GAP_LINK, GAP_DROPPED, GAP_UNRECORDED)

GAPS_KEPT: Final = 1000
"""Gaps remembered per board (older ones scroll out with their samples anyway)."""


@dataclass(frozen=True, slots=True)
class GapEntry:
    """Ticks ``first_tick..last_tick`` (inclusive) hold no sample: ``lost`` samples, for ``kind``."""

    index: int
    first_tick: int
    last_tick: int
    lost: int
    kind: str

    def wire(self) -> list[object]:
        return [self.first_tick, self.last_tick, self.lost, self.kind]


@dataclass(slots=True)
class Health:
    """What the link did for one board, cumulative since the server started."""

    samples: int = 0
    link_lost: int = 0
    dropped: int = 0
    unrecorded: int = 0
    gaps: int = 0
    segments: int = 0

    def as_dict(self) -> dict[str, int]:
        return {
            "samples": self.samples,
            "link_lost": self.link_lost,
            "dropped": self.dropped,
            "unrecorded": self.unrecorded,
            "gaps": self.gaps,
            "segments": self.segments,
        }


@dataclass
class BoardBuffer:
    """One board's recent samples (at most ``capacity`` rows) and gaps."""

    capacity: int
    rows: np.ndarray = field(init=False)
    start: int = field(init=False, default=0)
    end: int = field(init=False, default=0)
    offset: int = field(init=False, default=0)
    """Logical index of ``rows[0]``."""
    segment: int = field(init=False, default=0)
    segment_first_tick: int | None = field(init=False, default=None)
    """The first tick this server holds of the current segment (kept when it scrolls out)."""
    _step: int = field(init=False, default=0)
    """The smallest tick step seen in the segment (0 before two samples)."""
    last_rx_s: float = field(init=False, default=-math.inf)
    gaps: collections.deque[GapEntry] = field(init=False)
    gap_count: int = field(init=False, default=0)
    health: Health = field(init=False, default_factory=Health)
    extra: dict[str, object] = field(init=False, default_factory=dict)
    """Facts a source adds (MQTT state, the lease holder...), sent with the board's state."""

    def __post_init__(self) -> None:
        if self.capacity < 2:
            raise ValueError(f"buffer capacity must be at least 2 samples, got {self.capacity}")
        self.rows = np.zeros((2 * self.capacity, COLUMNS), dtype=np.float64)
        self.gaps = collections.deque(maxlen=GAPS_KEPT)

    # --- producer ---------------------------------------------------------------------------------------
    def append(self, row: tuple[float, ...]) -> bool:
        """Add one sample row (tick first); returns True when it started a new segment."""
        tick = row[TICK]
        restarted = False
        if self.end > self.start:
            last = self.rows[self.end - 1, TICK]
            if tick <= last:
                self._new_segment()
                restarted = True
            else:
                step = int(tick - last)
                if self._step == 0 or step < self._step:
                    self._step = step
        if self.segment_first_tick is None:
            self.segment_first_tick = int(tick)
        if self.end == len(self.rows):
            keep = self.capacity
            self.rows[:keep] = self.rows[self.end - keep : self.end]
            self.offset += self.end - keep
            self.start, self.end = 0, keep
        self.rows[self.end] = row
        self.end += 1
        if self.end - self.start > self.capacity:
            self.start = self.end - self.capacity
        self.health.samples += 1
        self.last_rx_s = row[1]
        return restarted

    def add_gap(self, first_tick: int, last_tick: int, lost: int, kind: str) -> GapEntry:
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
        else:
            self.health.unrecorded += lost
        return entry

    def _new_segment(self) -> None:
        self.offset += self.end
        self.start = self.end = 0
        self.segment += 1
        self.segment_first_tick = None
        self._step = 0
        self.gaps.clear()
        self.health.segments += 1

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

    def gaps_from(self, index: int) -> list[GapEntry]:
        """Gaps with an index of at least ``index``, oldest first."""
        return [gap for gap in self.gaps if gap.index >= index]
