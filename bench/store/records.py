"""Rows the store reads back (no I/O here): one type per table, their fields the table's columns."""

from __future__ import annotations

import collections
import json
from dataclasses import dataclass
from typing import Any

from bench.store.schema import EVENT_COLUMNS, GAP_COLUMNS, SAMPLE_COLUMNS


class SampleRecord(collections.namedtuple("SampleRecord", SAMPLE_COLUMNS)):
    """One stored sample (columns: :data:`bench.store.schema.SAMPLE_COLUMNS`); ``time_s = (tick -
    start_tick) * tick_s`` of its run. Fields a schema 1 database lacks read as None."""

    __slots__ = ()


class GapRecord(collections.namedtuple("GapRecord", GAP_COLUMNS)):
    """Ticks ``first_tick..last_tick`` (inclusive) of ``board`` hold no sample: ``link_lost`` never arrived,
    ``dropped`` were discarded by a full consumer queue (columns: :data:`bench.store.schema.GAP_COLUMNS`)."""

    __slots__ = ()

    @property
    def lost_samples(self) -> int:
        """Samples missing in the gap, whatever the cause."""
        return self.link_lost + self.dropped


class EventRecord(collections.namedtuple("EventRecord", EVENT_COLUMNS)):
    """One stored run event (columns: :data:`bench.store.schema.EVENT_COLUMNS`)."""

    __slots__ = ()


@dataclass(frozen=True, slots=True)
class RunInfo:
    """One row of the runs table; ``interrupted`` is True when the run never ended (status still
    ``started`` after its writer is gone: a crash or SIGKILL)."""

    run_id: int
    experiment: str
    status: str
    started_at: str
    ended_at: str | None
    start_tick: int
    tick_s: float
    metadata: dict[str, Any]

    @property
    def completed(self) -> bool:
        """True only for a run that ended normally."""
        return self.status == "completed"

    @staticmethod
    def from_row(row: tuple[Any, ...]) -> RunInfo:
        """Build from ``SELECT run_id, experiment, status, started_at, ended_at, start_tick, tick_s,
        metadata``."""
        run_id, experiment, status, started_at, ended_at, start_tick, tick_s, metadata = row
        return RunInfo(
            run_id, experiment, status, started_at, ended_at, start_tick, tick_s, json.loads(metadata)
        )
