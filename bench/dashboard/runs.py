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

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from bench.campaign.layout import CAMPAIGN_INFO, RUNS_DIR
from bench.dashboard.decimate import minmax_series
from bench.errors import StoreError
from bench.mqtt.topics import format_board
from bench.records import SAMPLE_FIELDS
from bench.store import RunStore
from bench.store.export import csv_row
from bench.store.schema import SAMPLE_COLUMNS
from protocol.values import TELEMETRY_SETPOINT_UNIT

CALIBRATION_DBS: Final = "calibration-*.db"
"""A results folder's valve calibration recordings (beside their documents, bench/campaign/runner.py)."""
DEFAULT_POINTS: Final = 4000
MAX_POINTS: Final = 20_000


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
    column: str = ""
    kind: str = ""
    started: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "db": str(self.db),
            "run_id": self.run_id,
            "label": self.label,
            "experiment": self.experiment,
            "status": self.status,
            "boards": [format_board(b) for b in self.boards],
            "samples": self.samples,
            "column": self.column,
            "kind": self.kind,
            "started": self.started,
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
        found = [(db, root / RUNS_DIR) for db in sorted((root / RUNS_DIR).glob("*/*.db"))]
        found += [(db, root) for db in sorted(root.glob(CALIBRATION_DBS))]
        for db, base in found:
            try:
                runs.extend(_runs_of(db, base))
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
                meta = info.metadata if isinstance(info.metadata, dict) else {}
                about = meta.get("run") if isinstance(meta.get("run"), dict) else {}
                key = about.get("key")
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
                        str(about.get("column") or ""),
                        str(about.get("kind") or ""),
                        str(meta.get("host_start_time") or ""),
                    )
                )
            return out
    except (StoreError, OSError, ValueError) as exc:  # corrupt, empty, foreign or unreadable
        raise RunsError(f"{db}: not a run database ({exc})") from None


SETPOINT_SERIES: Final[dict[str, str]] = {"mm": "setpoint_mm", "N": "setpoint_n", "PWM": "setpoint_pwm"}
"""The telemetry setpoint, split by the unit of the sample's mode (protocol.values.TELEMETRY_SETPOINT_UNIT):
a position target on the mm axis, a force setpoint or compliance's r_F on the N axis, the rest as PWM."""
SETPOINT_LABELS: Final[dict[str, str]] = {
    "setpoint_mm": "target (position modes)",
    "setpoint_n": "force setpoint / r_F (force, compliance)",
    "setpoint_pwm": "setpoint (other modes)",
}
PLOTTED: Final = tuple(f for f in SAMPLE_FIELDS if f.name not in ("board", "tick"))
"""Every recorded sample field but the board and the tick (x is the run's time_s)."""
STEP_LABELS: Final = ("step", "target step", "step 1", "mass on")
"""Plan steps a run is aligned at in the viewer (its first one of these), in this order of preference."""


def series_fields() -> list[dict[str, str]]:
    """The series the viewer offers: every recorded field (from the record specification), the setpoint
    split by its mode's unit."""
    out: list[dict[str, str]] = []
    for f in PLOTTED:
        if f.name == "setpoint":
            out += [
                {"name": n, "unit": u, "label": SETPOINT_LABELS[n], "doc": f.doc}
                for u, n in SETPOINT_SERIES.items()
            ]
        else:
            out.append({"name": f.name, "unit": f.unit, "label": f.name, "doc": f.doc})
    return out


def load_run(
    db: str | Path,
    run_id: int,
    board: int | None = None,
    points: int = DEFAULT_POINTS,
    window_s: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """One run's recorded fields against its time_s (only ``window_s`` of it when given), decimated to
    about ``points`` points, its gaps, and where its step is (:func:`step_time_s`)."""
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
    raw = {
        f.name: np.fromiter((_num(getattr(r, f.name)) for r in rows), np.float64, len(rows)) for f in PLOTTED
    }
    signals = _split_setpoint(raw)
    step_s = step_time_s(info.metadata, info.tick_s, time_s, raw["setpoint"], raw["mode"])
    if window_s is not None:
        keep = (time_s >= window_s[0]) & (time_s <= window_s[1])
        time_s = time_s[keep]
        signals = {name: values[keep] for name, values in signals.items()}
    names = list(signals)
    x, decimated = minmax_series(time_s, [signals[n] for n in names], points)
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
        "shown": len(time_s),
        "decimated": len(x) < len(time_s),
        "step_s": step_s,
        "fields": series_fields(),
        "time_s": _list(x),
        "signals": {name: _list(values) for name, values in zip(names, decimated, strict=True)},
        "gaps": [
            [
                (g.first_tick - info.start_tick) * info.tick_s,
                (g.last_tick - info.start_tick) * info.tick_s,
                g.lost_samples,
            ]
            for g in gaps
        ],
    }


def _split_setpoint(raw: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    units = np.array(
        [TELEMETRY_SETPOINT_UNIT.get(int(m), "PWM") if math.isfinite(m) else "" for m in raw["mode"]]
    )
    for name, values in raw.items():
        if name != "setpoint":
            out[name] = values
            continue
        for unit, series in SETPOINT_SERIES.items():
            out[series] = np.where(units == unit, values, np.nan)
    return out


def step_time_s(
    metadata: Any, tick_s: float, time_s: np.ndarray, setpoint: np.ndarray, mode: np.ndarray
) -> float | None:
    """When a run's step happens, in its time_s: its plan's first step of :data:`STEP_LABELS` (the run's
    metadata), else the first sample whose setpoint differs from the one before it in the same mode; None
    when neither says."""
    plan = (metadata.get("plan") if isinstance(metadata, dict) else None) or []
    record = next((s for s in plan if isinstance(s, dict) and s.get("label") == "record"), None)
    if record is not None:
        for label in STEP_LABELS:
            step = next((s for s in plan if isinstance(s, dict) and s.get("label") == label), None)
            if step is not None:
                return round((int(step["tick"]) - int(record["tick"])) * tick_s, 6)
    if len(time_s) < 2:
        return None
    changed = (np.abs(np.diff(setpoint)) > 1e-9) & (mode[1:] == mode[:-1])
    found = np.flatnonzero(changed)
    return float(time_s[found[0] + 1]) if len(found) else None


def csv_window(db: Path, run_id: int, board: int, first_s: float, last_s: float) -> str:
    """The samples of ``board`` with ``first_s <= time_s <= last_s``, as ``pneumo-bench export --csv``
    writes them (the same columns, the same number formats: bench.store.export)."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(SAMPLE_COLUMNS)
    try:
        with RunStore.open(db) as store:
            for sample in store.iter_samples(run_id, board):
                if first_s <= sample.time_s <= last_s:
                    writer.writerow(csv_row(sample))
    except (StoreError, OSError) as exc:
        raise RunsError(f"{db}: {exc}") from None
    return out.getvalue()


def _num(value: Any) -> float:
    return math.nan if value is None else float(value)


def _list(values: np.ndarray) -> list[float | None]:
    """JSON has no NaN: a missing value is null."""
    rounded = np.round(values, 4)
    return [None if math.isnan(v) else v for v in rounded.tolist()]
