"""A run database: create it, start and finish runs, read back samples and gaps."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from bench.errors import StoreError, UsageError
from bench.store.connection import connect, schema_version, stored_descriptor
from bench.store.records import EventRecord, GapRecord, RunInfo, SampleRecord
from bench.store.schema import (
    EVENT_COLUMNS,
    GAP_COLUMNS,
    JSON_EVENT_COLUMNS,
    LEGACY_GAP_COLUMNS,
    RUN_STATUS_STARTED,
    RUN_STATUSES,
    SAMPLE_COLUMNS,
    SCHEMA_VERSION,
)

_RUN_COLUMNS = "run_id, experiment, status, started_at, ended_at, start_tick, tick_s, metadata"


def utc_now_iso() -> str:
    """The current UTC time as ISO 8601 with microseconds (the runs table's time format)."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


class RunStore:
    """The runs of one database file. Not thread-safe; the :class:`bench.store.SampleWriter` has its own
    connection."""

    def __init__(self, path: str | Path, *, create: bool = False) -> None:
        self.path = Path(path)
        self._conn: sqlite3.Connection | None = connect(self.path, create=create)
        self._columns: dict[str, frozenset[str]] = {}
        self.schema = schema_version(self._conn)
        """The database's schema: :data:`bench.store.schema.SCHEMA_VERSION`, or an older one read only."""

    @classmethod
    def create(cls, path: str | Path) -> RunStore:
        """Open ``path``, creating the file and its tables if needed."""
        return cls(path, create=True)

    @classmethod
    def open(cls, path: str | Path) -> RunStore:
        """Open an existing run database (refused with :class:`StoreError` if it is not one)."""
        return cls(path, create=False)

    def __enter__(self) -> RunStore:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection; idempotent."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    @property
    def conn(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"run database {str(self.path)!r} is closed")
        return self._conn

    def _require_writable(self) -> None:
        if self.schema != SCHEMA_VERSION:
            raise StoreError(f"run database {str(self.path)!r} has schema {self.schema}, read only here")

    # --- runs -------------------------------------------------------------------------------------------
    def start_run(
        self, experiment: str, metadata: dict[str, Any], *, tick_s: float, start_tick: int = 0
    ) -> int:
        """Insert a run with status ``started`` and commit it at once; return its run id.

        ``metadata`` must be JSON-serialisable (see :func:`bench.store.run_metadata`); ``start_tick`` is the
        device tick at which the run's ``time_s`` is 0, ``tick_s`` the device's sample time Ts in s.
        """
        self._require_writable()
        if not isinstance(experiment, str) or not experiment:
            raise UsageError(f"experiment name must be a non-empty string, got {experiment!r}")
        if not (isinstance(tick_s, float | int) and tick_s > 0):
            raise UsageError(f"tick_s must be a positive number of seconds, got {tick_s!r}")
        if not isinstance(start_tick, int) or start_tick < 0:
            raise UsageError(f"start_tick must be a non-negative integer, got {start_tick!r}")
        try:
            text = json.dumps(metadata, sort_keys=True)
        except (TypeError, ValueError) as exc:
            raise UsageError(f"run metadata is not JSON-serialisable: {exc}") from exc
        cur = self.conn.execute(
            "INSERT INTO runs (experiment, status, started_at, start_tick, tick_s, metadata)"
            " VALUES (?, ?, ?, ?, ?, ?)",
            (experiment, RUN_STATUS_STARTED, utc_now_iso(), start_tick, float(tick_s), text),
        )
        run_id = cur.lastrowid
        assert run_id is not None
        return run_id

    def finish_run(self, run_id: int, status: str, *, extra_metadata: dict[str, Any] | None = None) -> None:
        """Set a started run's final status (completed, aborted, failed) and end time; merge
        ``extra_metadata`` into its metadata. Finishing a run twice is refused."""
        if status not in RUN_STATUSES or status == RUN_STATUS_STARTED:
            raise UsageError(f"final run status must be one of completed, aborted, failed; got {status!r}")
        self._require_writable()
        info = self.run(run_id)
        if info.status != RUN_STATUS_STARTED:
            raise StoreError(f"run {run_id} already ended with status {info.status!r}")
        metadata = dict(info.metadata)
        if extra_metadata:
            metadata.update(extra_metadata)
        self.conn.execute(
            "UPDATE runs SET status = ?, ended_at = ?, metadata = ? WHERE run_id = ?",
            (status, utc_now_iso(), json.dumps(metadata, sort_keys=True), run_id),
        )

    def run(self, run_id: int) -> RunInfo:
        """The run with this id (:class:`StoreError` if there is none)."""
        row = self.conn.execute(f"SELECT {_RUN_COLUMNS} FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        if row is None:
            raise StoreError(f"run database {str(self.path)!r} has no run {run_id}")
        return RunInfo.from_row(row)

    def runs(self) -> list[RunInfo]:
        """Every run, oldest first."""
        rows = self.conn.execute(f"SELECT {_RUN_COLUMNS} FROM runs ORDER BY run_id").fetchall()
        return [RunInfo.from_row(row) for row in rows]

    # --- samples and gaps ------------------------------------------------------------------------------
    def iter_samples(self, run_id: int, board: int | None = None) -> Iterator[SampleRecord]:
        """The run's samples ordered by board then tick (one board only if ``board`` is given)."""
        self.run(run_id)
        stored = self.stored_columns("samples")
        columns = ", ".join(name if name in stored else "NULL" for name in SAMPLE_COLUMNS)
        sql = f"SELECT {columns} FROM samples WHERE run_id = ?"
        params: tuple[int, ...] = (run_id,)
        if board is not None:
            sql += " AND board = ?"
            params = (run_id, board)
        for row in self.conn.execute(sql + " ORDER BY board, tick", params):
            yield SampleRecord(*row)

    def stored_columns(self, table: str) -> frozenset[str]:
        """The columns ``table`` of this database has: a database written before a field was added to the
        record specification reads that field back as None."""
        if table not in self._columns:
            rows = self.conn.execute("SELECT name FROM pragma_table_info(?)", (table,)).fetchall()
            self._columns[table] = frozenset(row[0] for row in rows)
        return self._columns[table]

    def descriptor(self) -> dict[str, Any] | None:
        """The stream's descriptor the database was created with (None before databases kept one)."""
        return stored_descriptor(self.conn)

    def samples(self, run_id: int, board: int | None = None) -> list[SampleRecord]:
        """:meth:`iter_samples` as a list."""
        return list(self.iter_samples(run_id, board))

    def sample_count(self, run_id: int) -> int:
        """How many samples the run holds (all boards)."""
        return int(
            self.conn.execute("SELECT COUNT(*) FROM samples WHERE run_id = ?", (run_id,)).fetchone()[0]
        )

    def boards(self, run_id: int) -> list[int]:
        """The board addresses that have samples in the run."""
        rows = self.conn.execute(
            "SELECT DISTINCT board FROM samples WHERE run_id = ? ORDER BY board", (run_id,)
        )
        return [int(row[0]) for row in rows]

    def gaps(self, run_id: int) -> list[GapRecord]:
        """The run's lost-sample ranges ordered by board then first tick."""
        self.run(run_id)
        if self.schema != SCHEMA_VERSION:
            return self._legacy_gaps(run_id)
        rows = self.conn.execute(
            f"SELECT {', '.join(GAP_COLUMNS)} FROM gaps WHERE run_id = ? ORDER BY board, first_tick",
            (run_id,),
        )
        return [GapRecord(*row) for row in rows]

    def _legacy_gaps(self, run_id: int) -> list[GapRecord]:
        """Schema 1 held one row per cause; the rows of one range become one gap."""
        rows = self.conn.execute(
            f"SELECT {', '.join(LEGACY_GAP_COLUMNS)} FROM gaps WHERE run_id = ? ORDER BY board, first_tick",
            (run_id,),
        )
        merged: dict[tuple[int, int, int], list[int]] = {}
        for _, board, first, last, lost, cause in rows:
            counts = merged.setdefault((board, first, last), [0, 0])
            counts[0 if cause == "link" else 1] += lost
        return [GapRecord(run_id, b, f, la, link, dropped) for (b, f, la), (link, dropped) in merged.items()]

    def events(self, run_id: int) -> list[EventRecord]:
        """The run's events in the order they were recorded (none in a schema 1 database)."""
        self.run(run_id)
        if self.schema != SCHEMA_VERSION:
            return []
        rows = self.conn.execute(
            f"SELECT {', '.join(EVENT_COLUMNS)} FROM events WHERE run_id = ? ORDER BY rowid", (run_id,)
        )
        json_at = [i for i, name in enumerate(EVENT_COLUMNS) if name in JSON_EVENT_COLUMNS]
        records = []
        for row in rows:
            values = list(row)
            for at in json_at:
                values[at] = json.loads(values[at])
            records.append(EventRecord(*values))
        return records
