"""Recorded runs as arrays for analysis: read back from the run databases of a campaign's results.

Each run database holds one run whose metadata (written by the campaign runner) says which column,
experiment, variant and repeat it is, the experiment's parameters, the plan's events as executed (with
their times from the record start) and every register value at the start.
"""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from bench.errors import StoreError
from bench.records import STORED_SAMPLE_FIELDS
from bench.store import RunStore

FloatArray = NDArray[np.float64]


SAMPLE_NAMES: Final[tuple[str, ...]] = tuple(f.name for f in STORED_SAMPLE_FIELDS)
"""The columns of :attr:`RunData.samples`: every field of a stored sample (bench.records)."""


def sample_arrays(
    rows: Sequence[Sequence[Any]], names: Sequence[str] = SAMPLE_NAMES, first: int = 1
) -> dict[str, FloatArray]:
    """Samples as one float64 array per field: ``rows`` hold ``names`` from column ``first`` on (stored
    samples, :class:`bench.store.SampleRecord`, after their run id; a stream's
    :class:`~bench.records.TelemetrySample` from 0). A field a database lacks (None) is NaN."""
    end = first + len(names)
    cut = [row[first:end] for row in rows]
    try:
        table = np.array(cut, dtype=np.float64).reshape(len(rows), len(names))
    except TypeError:  # a None: a field this database has no column for
        table = np.array([[math.nan if v is None else v for v in row] for row in cut], dtype=np.float64)
        table = table.reshape(len(rows), len(names))
    return {name: table[:, at].copy() for at, name in enumerate(names)}


@dataclass
class RunData:
    """One run's samples (one board) as arrays on the device-time axis (s, 0 at the record start).

    :attr:`samples` holds every field of the stored sample (:data:`bench.records.STORED_SAMPLE_FIELDS`), so a
    field added to the record specification is here with no edit; the properties name the ones the analysis
    uses."""

    key: str
    column: str
    experiment: str
    kind: str
    variant: str
    repeat: int
    params: Mapping[str, Any]
    status: str
    db_path: Path
    samples: Mapping[str, FloatArray]
    """Field name -> float64 array (NaN where the database lacks the field), one value per sample."""
    error: str = ""
    """Why the run did not complete, as its database says ("" when it did)."""
    events: list[dict[str, Any]] = field(default_factory=list)
    registers: Mapping[str, float] = field(default_factory=dict)
    lost_samples: int = 0
    plant: str = ""
    mounting: str = ""
    """How the cylinder was mounted, as the fixture reported it ("" when nothing reported it: hardware)."""
    calibration: Mapping[str, Any] | None = None
    """The valve calibration whose registers the run wrote (None: the column had none)."""

    def column_of(self, name: str) -> FloatArray:
        """The samples' ``name`` field; a field the run lacks is NaN (zeros for :data:`FLAG_FIELDS`)."""
        values = self.samples.get(name)
        if values is None:
            n = len(self.samples.get("time_s", ()))
            return np.zeros(n) if name in FLAG_FIELDS else np.full(n, math.nan)
        return values

    @property
    def time_s(self) -> FloatArray:
        return self.column_of("time_s")

    @property
    def position_mm(self) -> FloatArray:
        return self.column_of("position_mm")

    @property
    def force_n(self) -> FloatArray:
        return self.column_of("force_n")

    @property
    def pwm(self) -> FloatArray:
        return self.column_of("pwm")

    @property
    def setpoint(self) -> FloatArray:
        return self.column_of("setpoint")

    @property
    def mode(self) -> NDArray[np.int64]:
        """The MODE code of each sample."""
        return _codes(self.column_of("mode"))

    @property
    def faults(self) -> NDArray[np.int64]:
        """The FAULTS register with each sample (latched fault bits; 0 where a database lacks them)."""
        return _codes(self.column_of("faults"))

    @property
    def completed(self) -> bool:
        """True when the run ended normally."""
        return self.status == "completed"

    def event_time(self, label: str) -> float | None:
        """Time (s from the record start) at which the step labelled ``label`` took effect, if it did."""
        for e in self.events:
            if e.get("label") == label and e.get("time_s") is not None:
                return float(e["time_s"])
        return None

    def signal(self, quantity: str) -> FloatArray:
        """``position_mm``, ``force_n`` or ``pwm`` by name."""
        return {"position": self.position_mm, "force": self.force_n, "pwm": self.pwm}[quantity]


FLAG_FIELDS: Final = frozenset({"mode", "status", "faults"})
"""Codes and bit masks: a missing value reads 0 (no mode, no bit), not NaN."""


def _codes(values: FloatArray) -> NDArray[np.int64]:
    return np.nan_to_num(values, nan=0.0).astype(np.int64)


def load_run(db_path: Path | str, board: int | None = None) -> RunData:
    """The (last) run of one run database as :class:`RunData`."""
    path = Path(db_path)
    with RunStore.open(path) as store:
        runs = store.runs()
        if not runs:
            raise ValueError(f"run database {str(path)!r} holds no run")
        info = runs[-1]
        samples = store.samples(info.run_id, board)
        gaps = store.gaps(info.run_id)
    meta = info.metadata
    run = meta.get("run", {})
    boards = meta.get("boards", {})
    registers: Mapping[str, float] = {}
    if boards:
        registers = next(iter(boards.values())).get("registers", {})
    return RunData(
        key=str(run.get("key", path.stem)),
        column=str(run.get("column", "")),
        experiment=str(run.get("experiment", info.experiment)),
        kind=str(run.get("kind", "")),
        variant=str(run.get("variant", "")),
        repeat=int(run.get("repeat", 1)),
        params=dict(run.get("params", {})),
        status=info.status,
        db_path=path,
        samples=sample_arrays(samples),
        error=str(meta.get("error") or ""),
        events=list(meta.get("events", [])),
        registers=registers,
        lost_samples=sum(g.lost_samples for g in gaps),
        plant=str(meta.get("plant", "")),
        mounting=str(meta.get("mounting") or ""),
        calibration=meta.get("valve_calibration"),
    )


@dataclass(frozen=True)
class Unreadable:
    """A database the report could not read, and why (corrupt, empty, not a run database)."""

    path: Path
    reason: str


def read_runs(db_paths: Iterable[Path]) -> tuple[list[RunData], list[Unreadable]]:
    """:func:`load_run` of each database that holds a run, in the given order, and every database that
    could not be read with the reason: one bad file never hides the good runs beside it."""
    runs: list[RunData] = []
    bad: list[Unreadable] = []
    for p in db_paths:
        try:
            with RunStore.open(p) as store:
                if not store.runs():
                    continue
            runs.append(load_run(p))
        except (StoreError, sqlite3.DatabaseError, ValueError, KeyError, TypeError) as exc:
            bad.append(Unreadable(Path(p), str(exc) or type(exc).__name__))
    return runs, bad


def earlier_attempts(db_path: Path) -> list[Path]:
    """The databases of earlier attempts at the run of ``db_path`` that a resume set aside
    (``<stem>.interrupted-<n>.db`` beside it; bench/campaign/layout.py)."""
    return sorted(db_path.parent.glob(f"{db_path.stem}.interrupted-*.db"))


def load_runs(db_paths: Iterable[Path]) -> list[RunData]:
    """:func:`load_run` of each database that holds a run, in the given order (a run that failed before
    its record window opened leaves a database without one)."""
    out = []
    for p in db_paths:
        with RunStore.open(p) as store:
            if not store.runs():
                continue
        out.append(load_run(p))
    return out
