"""Crash-safe run logging: one SQLite (WAL) database per run, a batching writer, CSV export."""

from bench.store.export import export_database_csv, export_run_csv
from bench.store.metadata import file_sha256, run_metadata
from bench.store.records import EventRecord, GapRecord, RunInfo, SampleRecord
from bench.store.run_store import RunStore
from bench.store.schema import (
    RUN_STATUS_ABORTED,
    RUN_STATUS_COMPLETED,
    RUN_STATUS_FAILED,
    RUN_STATUS_STARTED,
    RUN_STATUSES,
)
from bench.store.writer import SampleWriter

__all__ = [
    "RUN_STATUSES",
    "RUN_STATUS_ABORTED",
    "RUN_STATUS_COMPLETED",
    "RUN_STATUS_FAILED",
    "RUN_STATUS_STARTED",
    "EventRecord",
    "GapRecord",
    "RunInfo",
    "RunStore",
    "SampleRecord",
    "SampleWriter",
    "export_database_csv",
    "export_run_csv",
    "file_sha256",
    "run_metadata",
]
