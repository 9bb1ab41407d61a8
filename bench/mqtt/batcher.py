"""Group telemetry samples into per-board batches (pure: time is passed in, no clock, no I/O)."""

from __future__ import annotations

from dataclasses import dataclass, field

from bench.mqtt.payloads import TelemetryBatch
from bench.records import TelemetrySample


@dataclass(slots=True)
class _Pending:
    rows: list[TelemetrySample] = field(default_factory=list)
    lost_samples: int = 0
    first_added_s: float = 0.0
    next_batch_seq: int = 0


class Batcher:
    """Collects samples per board; a batch is complete at ``batch_samples`` samples, or - via
    :meth:`flush_stale` - when its first sample has waited ``max_age_s`` (host seconds given by the caller).

    ``batch_seq`` counts each board's batches from 0: a subscriber that sees it jump knows batches were lost
    on the MQTT side. Serial-link losses reported with :meth:`add` / :meth:`note_lost` are carried in the
    next batch's ``lost_samples``.
    """

    def __init__(self, bench: str, batch_samples: int, max_age_s: float) -> None:
        if isinstance(batch_samples, bool) or not isinstance(batch_samples, int) or batch_samples < 1:
            raise ValueError(f"samples per batch must be an integer >= 1, got {batch_samples!r}")
        if not max_age_s > 0:
            raise ValueError(f"batch max age must be > 0 s, got {max_age_s!r}")
        self._bench = bench
        self._size = batch_samples
        self._max_age_s = max_age_s
        self._boards: dict[int, _Pending] = {}

    def add(
        self, board: int, row: TelemetrySample, now_s: float, lost_before: int = 0
    ) -> TelemetryBatch | None:
        """Add one sample; return the batch it completes, if any."""
        pending = self._boards.get(board)
        if pending is None:
            pending = self._boards[board] = _Pending()
        if not pending.rows:
            pending.first_added_s = now_s
        pending.rows.append(row)
        pending.lost_samples += lost_before
        if len(pending.rows) >= self._size:
            return self._take(board, pending)
        return None

    def note_lost(self, board: int, lost: int) -> None:
        """Record serial-link losses with no sample to attach them to (carried by the next batch)."""
        pending = self._boards.get(board)
        if pending is None:
            pending = self._boards[board] = _Pending()
        pending.lost_samples += lost

    def flush_stale(self, now_s: float) -> list[TelemetryBatch]:
        """Batches whose first sample was added at least ``max_age_s`` before ``now_s``."""
        return [
            self._take(board, pending)
            for board, pending in self._boards.items()
            if pending.rows and now_s - pending.first_added_s >= self._max_age_s
        ]

    def next_due_s(self) -> float | None:
        """When the oldest partly filled batch reaches ``max_age_s`` (None when no sample waits)."""
        firsts = [pending.first_added_s for pending in self._boards.values() if pending.rows]
        return min(firsts) + self._max_age_s if firsts else None

    def flush_all(self) -> list[TelemetryBatch]:
        """Every partly filled batch (end of a run, close)."""
        return [self._take(board, pending) for board, pending in self._boards.items() if pending.rows]

    def pending_samples(self) -> int:
        return sum(len(p.rows) for p in self._boards.values())

    def _take(self, board: int, pending: _Pending) -> TelemetryBatch:
        batch = TelemetryBatch(
            bench=self._bench,
            board=board,
            batch_seq=pending.next_batch_seq,
            lost_samples=pending.lost_samples,
            samples=tuple(pending.rows),
        )
        pending.next_batch_seq += 1
        pending.rows = []
        pending.lost_samples = 0
        return batch
