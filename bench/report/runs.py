"""Recorded runs as arrays for analysis: read back from the run databases of a campaign's results.

Each run database holds one run whose metadata (written by the campaign runner) says which column,
experiment, variant and repeat it is, the experiment's parameters, the plan's events as executed (with
their times from the record start) and every register value at the start.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bench.errors import StoreError
from bench.store import RunStore


@dataclass
class RunData:
    """One run's samples (one board) as arrays on the device-time axis (s, 0 at the record start)."""

    key: str
    column: str
    experiment: str
    kind: str
    variant: str
    repeat: int
    params: Mapping[str, Any]
    status: str
    db_path: Path
    time_s: NDArray[np.float64]
    position_mm: NDArray[np.float64]
    force_n: NDArray[np.float64]
    pwm: NDArray[np.float64]
    setpoint: NDArray[np.float64]
    mode: NDArray[np.int64]
    faults: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """The FAULTS register with each sample (latched fault bits)."""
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

    def signal(self, quantity: str) -> NDArray[np.float64]:
        """``position_mm``, ``force_n`` or ``pwm`` by name."""
        return {"position": self.position_mm, "force": self.force_n, "pwm": self.pwm}[quantity]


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
    cols = list(
        zip(
            *(
                (s.time_s, s.position_mm, s.force_n, s.pwm, s.setpoint, s.mode, s.faults or 0)
                for s in samples
            ),
            strict=True,
        )
    )
    if not cols:
        cols = [(), (), (), (), (), (), ()]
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
        time_s=np.asarray(cols[0], dtype=float),
        position_mm=np.asarray(cols[1], dtype=float),
        force_n=np.asarray(cols[2], dtype=float),
        pwm=np.asarray(cols[3], dtype=float),
        setpoint=np.asarray(cols[4], dtype=float),
        mode=np.asarray(cols[5], dtype=np.int64),
        faults=np.asarray(cols[6], dtype=np.int64),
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
