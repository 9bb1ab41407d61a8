"""The sample writer: a thread that batches samples and commits at least every 0.1 s of device time and
every 0.2 s of wall time.

Producers (the telemetry consumer in the event loop) call :meth:`SampleWriter.add`, which only turns the
sample into a row tuple and puts it on a queue: it never blocks on the disk. The writer thread owns its
own sqlite connection and commits the batch as soon as it spans ``commit_ticks`` ticks of device time or its
oldest row is ``commit_interval_s`` old (or on :meth:`flush` / :meth:`close`), whichever comes first: an
emulator in lockstep runs tens of times faster than real time, so a wall-time rule alone would leave
seconds of device time in memory. A SIGKILL at any moment loses at most the uncommitted batch; everything
committed is in the WAL file. :attr:`SampleWriter.committed_tick` tells a producer how far the record is
durable (the executor grants a lockstep device no more than a bounded lead beyond it).
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

from bench.errors import StoreError, UsageError
from bench.records import SAMPLE_FIELDS, STORED_SAMPLE_FIELDS, TIME_FIELD, Gap, RunEvent, TelemetrySample
from bench.store.connection import connect
from bench.store.schema import (
    EVENT_COLUMNS,
    INSERT_EVENT_SQL,
    INSERT_GAP_SQL,
    INSERT_SAMPLE_SQL,
    JSON_EVENT_COLUMNS,
)

COMMIT_INTERVAL_S: float = 0.2
"""Longest wall time a sample stays in memory before it is committed to the run database."""

COMMIT_TICKS: int = 10
"""Most device ticks a batch spans before it is committed (0.1 s at Ts = 0.01 s)."""

WRITER_QUEUE_POLL_S: float = 0.02
"""How often the writer thread wakes when nothing arrives, to honour the commit interval."""

_SAMPLE = 0
_GAP = 1
_EVENT = 2
_FLUSH = 3
_STOP = 4
_ROWS = (_SAMPLE, _GAP, _EVENT)

_N_SAMPLE_FIELDS = len(SAMPLE_FIELDS)
_TIME_AT = STORED_SAMPLE_FIELDS.index(TIME_FIELD)
"""A sample row is (run_id, the sample's fields with time_s inserted where the stored sample has it)."""
_JSON_EVENT_AT = tuple(i for i, name in enumerate(EVENT_COLUMNS[1:]) if name in JSON_EVENT_COLUMNS)

CommitCallback = Callable[[int, int], None]
"""Called in the writer thread after each commit with (samples committed so far, gaps committed so far)."""


class SampleWriter:
    """Batching, crash-safe writer of one run's samples and gaps."""

    def __init__(
        self,
        path: str | Path,
        run_id: int,
        *,
        tick_s: float,
        start_tick: int = 0,
        commit_interval_s: float = COMMIT_INTERVAL_S,
        commit_ticks: int = COMMIT_TICKS,
        on_commit: CommitCallback | None = None,
    ) -> None:
        if not commit_interval_s > 0:
            raise UsageError(f"commit_interval_s must be positive, got {commit_interval_s!r}")
        if commit_ticks < 1:
            raise UsageError(f"commit_ticks must be at least 1, got {commit_ticks!r}")
        self.path = Path(path)
        self.run_id = run_id
        self.tick_s = float(tick_s)
        self.start_tick = int(start_tick)
        self.commit_interval_s = float(commit_interval_s)
        self.commit_ticks = int(commit_ticks)
        self._on_commit = on_commit
        self._queue: queue.SimpleQueue[tuple[int, Any]] = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._closed = False
        self.committed_samples = 0
        self.committed_gaps = 0
        self.commits = 0
        self.committed_tick: int | None = None
        """The last tick whose sample (or gap) is committed, None before the first commit."""
        conn = connect(self.path, create=False)
        if conn.execute("SELECT 1 FROM runs WHERE run_id = ?", (run_id,)).fetchone() is None:
            conn.close()
            raise StoreError(f"run database {str(self.path)!r} has no run {run_id}")
        self._thread = threading.Thread(
            target=self._run, args=(conn,), name=f"store-writer run {run_id}", daemon=True
        )
        self._thread.start()

    def __enter__(self) -> SampleWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # --- producer side (any thread) ---------------------------------------------------------------------
    def add(self, sample: TelemetrySample) -> None:
        """Queue one sample (and the gap before it, if the sample carries one in ``sample.gap``)."""
        self._check_usable()
        values = [self.run_id, *sample[:_N_SAMPLE_FIELDS]]
        values.insert(_TIME_AT + 1, (sample.tick - self.start_tick) * self.tick_s)
        gap = sample.gap
        if gap is not None:
            self.add_gap(gap)
        self._queue.put((_SAMPLE, (values, sample.tick)))

    def add_gap(self, gap: Gap) -> None:
        """Queue a lost-sample range."""
        self._check_usable()
        if gap.last_tick < gap.first_tick:
            raise UsageError(f"gap last_tick {gap.last_tick} is before first_tick {gap.first_tick}")
        if gap.link_lost or gap.dropped:
            self._queue.put((_GAP, ((self.run_id, *gap), gap.last_tick)))

    def add_event(self, event: RunEvent) -> None:
        """Queue a run event."""
        self._check_usable()
        values = list(event)
        for at in _JSON_EVENT_AT:
            values[at] = json.dumps(values[at], sort_keys=True)
        self._queue.put((_EVENT, ((self.run_id, *values), None)))

    def flush(self, timeout: float | None = None) -> None:
        """Block until everything queued so far is committed."""
        self._check_usable()
        done = threading.Event()
        self._queue.put((_FLUSH, done))
        deadline = None if timeout is None else time.monotonic() + timeout
        while not done.wait(WRITER_QUEUE_POLL_S):
            if not self._thread.is_alive():
                break
            if deadline is not None and time.monotonic() > deadline:
                raise StoreError(f"run database {str(self.path)!r}: flush did not finish within {timeout} s")
        self._raise_pending()

    def close(self) -> None:
        """Commit what is queued and stop the thread; idempotent. Raises a pending write error."""
        if not self._closed:
            self._closed = True
            self._queue.put((_STOP, None))
            self._thread.join()
        self._raise_pending()

    def _check_usable(self) -> None:
        if self._closed:
            raise StoreError(f"sample writer of run {self.run_id} is closed")
        self._raise_pending()

    def _raise_pending(self) -> None:
        if self._error is not None:
            raise StoreError(
                f"writing run {self.run_id} to {str(self.path)!r} failed: {self._error}"
            ) from self._error

    # --- writer thread --------------------------------------------------------------------------------
    def _run(self, conn: Any) -> None:
        batch: tuple[list[Any], list[Any], list[Any]] = ([], [], [])
        pending = 0
        oldest = 0.0
        first_tick: int | None = None
        last_tick: int | None = None
        try:
            while True:
                if pending:
                    wait = max(0.0, oldest + self.commit_interval_s - time.monotonic())
                else:
                    wait = WRITER_QUEUE_POLL_S
                try:
                    kind, item = self._queue.get(timeout=wait)
                except queue.Empty:
                    kind, item = -1, None
                if kind in _ROWS:
                    row, tick = item
                    if not pending:
                        oldest = time.monotonic()
                    batch[kind].append(row)
                    pending += 1
                    if tick is not None:
                        first_tick = tick if first_tick is None else first_tick
                        last_tick = tick if last_tick is None else max(last_tick, tick)
                    spans = last_tick is not None and last_tick - first_tick + 1 >= self.commit_ticks
                    if not spans and time.monotonic() - oldest < self.commit_interval_s:
                        continue
                due = (
                    kind in (_FLUSH, _STOP)
                    or kind in _ROWS
                    or time.monotonic() - oldest >= self.commit_interval_s
                )
                if pending and due:
                    self._commit(conn, *batch, last_tick)
                    batch, pending = ([], [], []), 0
                    first_tick = last_tick = None
                if kind == _FLUSH:
                    item.set()
                elif kind == _STOP:
                    return
        except BaseException as exc:  # a disk error must reach the producer, not die with the thread
            self._error = exc
            self._drain_flush_waiters()
        finally:
            conn.close()

    def _commit(
        self, conn: Any, samples: list[Any], gaps: list[Any], events: list[Any], last_tick: int | None
    ) -> None:
        conn.execute("BEGIN")
        try:
            if samples:
                conn.executemany(INSERT_SAMPLE_SQL, samples)
            if gaps:
                conn.executemany(INSERT_GAP_SQL, gaps)
            if events:
                conn.executemany(INSERT_EVENT_SQL, events)
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        self.committed_samples += len(samples)
        self.committed_gaps += len(gaps)
        self.commits += 1
        if last_tick is not None and (self.committed_tick is None or last_tick > self.committed_tick):
            self.committed_tick = last_tick
        if self._on_commit is not None:
            self._on_commit(self.committed_samples, self.committed_gaps)

    def _drain_flush_waiters(self) -> None:
        """After a failure, release anyone blocked in :meth:`flush` (they then see the error)."""
        while True:
            try:
                kind, item = self._queue.get_nowait()
            except queue.Empty:
                return
            if kind == _FLUSH:
                item.set()
