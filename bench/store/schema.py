"""The run database's tables (SQLite, WAL journal), generated from the record specification.

Tables: ``runs`` (one row per run), ``samples``, ``gaps`` and ``events``; the last three hold every field of
:data:`bench.records.SAMPLE_FIELDS`, :data:`~bench.records.GAP_FIELDS` and :data:`~bench.records.EVENT_FIELDS`
(a field added there is a column here), keyed by ``run_id``. A sample is stored as
:data:`~bench.records.STORED_SAMPLE_FIELDS`, with ``time_s``, the run's device time ``(tick - start_tick) *
tick_s`` (``tick_s`` = Ts, stored with the run), so the device tick stays the time base. ``store_meta`` keeps
the stream's descriptor (:func:`bench.records.descriptor`) under :data:`DESCRIPTOR_KEY`.

One database per run: the ``runs`` table normally holds one row, but nothing breaks if a caller stores
several runs in one file. Databases of schema 1 (before faults, the stream sequence number and events were
stored) are read, never written: a column a database lacks reads back as None, and
:data:`LEGACY_GAP_COLUMNS` says how a schema 1 gaps table holds its counts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

from bench.records import EVENT_FIELDS, GAP_FIELDS, SQL_TYPES, STORED_SAMPLE_FIELDS, RecordField

SCHEMA_VERSION: Final = 2
"""Bumped when a table changes. Schema 2 added samples.faults, samples.seq, the events table, and gaps with
their link and consumer counts in one row."""
READABLE_SCHEMAS: Final = frozenset({1, SCHEMA_VERSION})
"""Schemas this bench reads; it writes only :data:`SCHEMA_VERSION`."""

RUN_STATUS_STARTED: Final = "started"
RUN_STATUS_COMPLETED: Final = "completed"
RUN_STATUS_ABORTED: Final = "aborted"
RUN_STATUS_FAILED: Final = "failed"
RUN_STATUSES: Final = (RUN_STATUS_STARTED, RUN_STATUS_COMPLETED, RUN_STATUS_ABORTED, RUN_STATUS_FAILED)
"""A run is ``started`` until it ends; one still ``started`` after its writer is gone was interrupted."""

DESCRIPTOR_KEY: Final = "descriptor"
"""The ``store_meta`` key of the stream's descriptor (JSON), written when the database is created."""

SAMPLE_COLUMNS: Final[tuple[str, ...]] = ("run_id", *(f.name for f in STORED_SAMPLE_FIELDS))
"""Column order of the samples table (and of the samples CSV export)."""
GAP_COLUMNS: Final[tuple[str, ...]] = ("run_id", *(f.name for f in GAP_FIELDS))
"""Column order of the gaps table (and of its CSV export)."""
EVENT_COLUMNS: Final[tuple[str, ...]] = ("run_id", *(f.name for f in EVENT_FIELDS))
"""Column order of the events table."""
JSON_EVENT_COLUMNS: Final[frozenset[str]] = frozenset(f.name for f in EVENT_FIELDS if f.type == "json")
"""Event columns stored as JSON text."""

LEGACY_GAP_COLUMNS: Final[tuple[str, ...]] = (
    "run_id",
    "board",
    "first_tick",
    "last_tick",
    "lost_samples",
    "cause",
)
"""A schema 1 gaps table: one row per cause (``link`` or ``consumer``)."""


def _column_sql(field: RecordField) -> str:
    null = "" if field.nullable else " NOT NULL"
    return f"    {field.name:<12} {SQL_TYPES[field.type]}{null}"


def _table(name: str, fields: Sequence[RecordField], extra: Sequence[str] = (), tail: str = "") -> str:
    columns = ["    run_id       INTEGER NOT NULL REFERENCES runs (run_id)", *extra]
    columns += [_column_sql(f) for f in fields]
    body = ",\n".join(columns + ([tail] if tail else []))
    return f"CREATE TABLE IF NOT EXISTS {name} (\n{body}\n)"


def _samples_table() -> str:
    return (
        _table("samples", STORED_SAMPLE_FIELDS, tail="    PRIMARY KEY (run_id, board, tick)")
        + " WITHOUT ROWID"
    )


SCHEMA_SQL: Final[str] = f"""
CREATE TABLE IF NOT EXISTS store_meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    run_id      INTEGER PRIMARY KEY AUTOINCREMENT,
    experiment  TEXT    NOT NULL,
    status      TEXT    NOT NULL CHECK (status IN ({", ".join(f"'{s}'" for s in RUN_STATUSES)})),
    started_at  TEXT    NOT NULL,
    ended_at    TEXT,
    start_tick  INTEGER NOT NULL,
    tick_s      REAL    NOT NULL,
    metadata    TEXT    NOT NULL
);
{_samples_table()};
{_table("gaps", GAP_FIELDS)};
CREATE INDEX IF NOT EXISTS gaps_by_run ON gaps (run_id, board, first_tick);
{_table("events", EVENT_FIELDS)};
"""
"""The schema 2 tables."""


def insert_sql(table: str, columns: Sequence[str], verb: str = "INSERT") -> str:
    """``INSERT INTO table (columns) VALUES (?, ...)``."""
    return f"{verb} INTO {table} ({', '.join(columns)}) VALUES ({', '.join('?' * len(columns))})"


INSERT_SAMPLE_SQL: Final = insert_sql("samples", SAMPLE_COLUMNS, "INSERT OR IGNORE")
"""A sample at a (run, board, tick) already stored is ignored: the first one recorded wins."""
INSERT_GAP_SQL: Final = insert_sql("gaps", GAP_COLUMNS)
INSERT_EVENT_SQL: Final = insert_sql("events", EVENT_COLUMNS)
