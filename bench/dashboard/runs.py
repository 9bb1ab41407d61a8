"""The runs viewer's data: the runs of a campaign results folder or of a run database, and one run's signals.

Read only: databases are opened with :class:`bench.store.RunStore` (schema 1 and 2), never written. A run
longer than the plot's width is decimated min/max (:func:`bench.dashboard.decimate.minmax_series`), so a
peak survives; gaps are returned as time ranges so the viewer draws them as gaps.

The viewer serves only what lies under the folder it was started on (:func:`confine`): a path outside it is
answered as one that does not exist, so the API tells nothing of the rest of the machine. A results folder
whose databases include a corrupt, empty or foreign file (or one that ``campaign resume`` kept as
``*.interrupted-N.db``) still lists its good runs; the bad files are listed apart, each with its error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from bench.campaign.layout import CAMPAIGN_INFO, RUNS_DIR
from bench.dashboard.decimate import minmax_series
from bench.errors import StoreError
from bench.mqtt.topics import format_board
from bench.store import RunStore

DEFAULT_POINTS: Final = 4000
MAX_POINTS: Final = 20_000
SIGNALS: Final = ("position_mm", "force_n", "setpoint", "pwm")
"""What the viewer plots of a run (x is the run's time_s)."""


class RunsError(ValueError):
    """A path or run the viewer cannot open; the message says why."""


class RunsNotFound(RunsError):
    """No such file or folder under the viewer's folder (also said of a path outside it)."""


def confine(root: Path, path: str | Path) -> Path:
    """``path`` (relative to ``root``, or absolute) resolved, if it exists under ``root``; RunsNotFound
    otherwise, outside ``root`` included, with the same message."""
    text = str(path)
    if not text or "\x00" in text:
        raise RunsNotFound(f"{text!r}: no results folder or run database under {root}")
    candidate = (root / Path(text).expanduser()).resolve()
    if not candidate.is_relative_to(root) or not candidate.exists():
        raise RunsNotFound(f"{text}: no results folder or run database under {root}")
    return candidate


@dataclass(frozen=True, slots=True)
class RunEntry:
    db: Path
    run_id: int
    label: str
    experiment: str
    status: str
    boards: tuple[int, ...]
    samples: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "db": str(self.db),
            "run_id": self.run_id,
            "label": self.label,
            "experiment": self.experiment,
            "status": self.status,
            "boards": [format_board(b) for b in self.boards],
            "samples": self.samples,
        }


def list_runs(path: str | Path) -> dict[str, Any]:
    """The runs under ``path``: a campaign results folder (every database in its ``runs/``; the ones that
    cannot be read are listed under ``unreadable`` with their error) or one run database. Raises
    :class:`RunsError` for anything else."""
    root = Path(path).expanduser()
    if not root.exists():
        raise RunsNotFound(f"{root}: no such file or folder")
    if root.is_dir():
        if not (root / CAMPAIGN_INFO).is_file():
            raise RunsError(f"{root} is not a campaign results folder (it has no {CAMPAIGN_INFO})")
        runs: list[RunEntry] = []
        unreadable: list[dict[str, str]] = []
        for db in sorted((root / RUNS_DIR).glob("*/*.db")):
            try:
                runs.extend(_runs_of(db, root / RUNS_DIR))
            except RunsError as exc:
                unreadable.append({"db": str(db.resolve()), "error": str(exc)})
        return {
            "path": str(root.resolve()),
            "kind": "results",
            "runs": [r.as_dict() for r in runs],
            "unreadable": unreadable,
        }
    entries = _runs_of(root, root.parent)
    return {
        "path": str(root.resolve()),
        "kind": "database",
        "runs": [r.as_dict() for r in entries],
        "unreadable": [],
    }


def _runs_of(db: Path, base: Path) -> list[RunEntry]:
    try:
        with RunStore.open(db) as store:
            out = []
            for info in store.runs():
                key = info.metadata.get("run", {}).get("key") if isinstance(info.metadata, dict) else None
                name = db.relative_to(base).with_suffix("").as_posix()
                label = str(key) if key else f"{name} #{info.run_id}"
                if "interrupted-" in db.name:
                    label += " (interrupted attempt)"
                out.append(
                    RunEntry(
                        db.resolve(),
                        info.run_id,
                        label,
                        info.experiment,
                        info.status,
                        tuple(store.boards(info.run_id)),
                        store.sample_count(info.run_id),
                    )
                )
            return out
    except (StoreError, OSError, ValueError) as exc:  # corrupt, empty, foreign or unreadable
        raise RunsError(f"{db}: not a run database ({exc})") from None


def load_run(
    db: str | Path, run_id: int, board: int | None = None, points: int = DEFAULT_POINTS
) -> dict[str, Any]:
    """One run's signals against its time_s, decimated to about ``points`` points, and its gaps."""
    if not 2 <= points <= MAX_POINTS:
        raise RunsError(f"points must be 2..{MAX_POINTS}, got {points}")
    path = Path(db)
    if not path.is_file():
        raise RunsError(f"{path}: no such run database")
    try:
        with RunStore.open(path) as store:
            info = store.run(run_id)
            boards = store.boards(run_id)
            if board is None:
                if not boards:
                    raise RunsError(f"run {run_id} of {path} holds no samples")
                board = boards[0]
            elif board not in boards:
                raise RunsError(f"run {run_id} of {path} has no samples of board {format_board(board)}")
            rows = store.samples(run_id, board)
            gaps = [g for g in store.gaps(run_id) if g.board == board]
    except (StoreError, OSError) as exc:
        raise RunsError(f"{path}: {exc}") from None
    time_s = np.fromiter((r.time_s for r in rows), dtype=np.float64, count=len(rows))
    columns = [
        np.fromiter((_num(getattr(r, name)) for r in rows), dtype=np.float64, count=len(rows))
        for name in SIGNALS
    ]
    x, decimated = minmax_series(time_s, columns, points)
    key = info.metadata.get("run", {}).get("key") if isinstance(info.metadata, dict) else None
    return {
        "db": str(path.resolve()),
        "run_id": run_id,
        "label": str(key) if key else f"{path.stem} #{run_id}",
        "experiment": info.experiment,
        "status": info.status,
        "board": format_board(board),
        "boards": [format_board(b) for b in boards],
        "tick_s": info.tick_s,
        "samples": len(rows),
        "decimated": len(x) < len(time_s),
        "time_s": _list(x),
        "signals": {name: _list(values) for name, values in zip(SIGNALS, decimated, strict=True)},
        "gaps": [
            [
                (g.first_tick - info.start_tick) * info.tick_s,
                (g.last_tick - info.start_tick) * info.tick_s,
                g.lost_samples,
            ]
            for g in gaps
        ],
    }


def _num(value: Any) -> float:
    return math.nan if value is None else float(value)


def _list(values: np.ndarray) -> list[float | None]:
    """JSON has no NaN: a missing value is null."""
    rounded = np.round(values, 4)
    return [None if math.isnan(v) else v for v in rounded.tolist()]
