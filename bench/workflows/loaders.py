"""Load identification records from a CSV file (any rig, a MATLAB export) or from a bench run database, as
the arrays :mod:`bench.identify` fits (:class:`bench.identify.data.IdentData`).

CSV: a header row naming the columns; the input and output columns are chosen by name. Gaps are found from
a ``tick`` column (device ticks, as the bench's CSV export writes) or else a ``time_s`` column, when present
(or the column named by ``time_column``). Empty or non-numeric cells are refused with their line number.
A row filter (:class:`RowFilter`, ``--where mode=5``) keeps only the rows whose column has a value; each
stretch of kept rows is a segment of its own (the rows left out between two stretches are an intended cut,
not lost samples), as a run database's samples are kept by their board mode.

Run database: the samples of one board of one run (:class:`bench.store.RunStore`); the gaps are the device
ticks missing between samples (the store's ``gaps`` table records the same ranges).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.identify.data import (
    IdentData,
    IndexGap,
    gaps_from_ticks,
    gaps_from_times,
    make_data,
    split_segments,
)
from bench.identify.errors import DataError
from bench.records import SAMPLE_FIELDS, TIME_FIELD
from bench.store import RunStore

TICK_COLUMN = "tick"
TIME_COLUMN = TIME_FIELD.name
OUTPUT_UNITS = {f.name: f.unit for f in SAMPLE_FIELDS if f.name in ("position_mm", "force_n")}
"""The bench's output columns and their units (the record specification's)."""


BENCH_EXPORT_COLUMNS: frozenset[str] = frozenset({"board", "tick", "mode", "pwm"})
"""Columns that mark a CSV as the bench's own export of a run (``pneumo-bench export``)."""

_FILTER = re.compile(r"^\s*([^=!<>\s][^=!<>]*?)\s*(!=|=)\s*(\S+)\s*$")


@dataclass(frozen=True)
class RowFilter:
    """Keep the rows where ``column`` equals (``op`` "=") or differs from (``op`` "!=") ``value``."""

    column: str
    op: str
    value: float

    @classmethod
    def parse(cls, text: str) -> RowFilter:
        """``mode=5`` or ``mode!=0``; DataError for anything else."""
        match = _FILTER.match(text)
        if match is None:
            raise DataError(f"row filter {text!r}: expected COLUMN=VALUE or COLUMN!=VALUE, e.g. mode=5")
        column, op, value = match.groups()
        try:
            number = float(value)
        except ValueError:
            raise DataError(f"row filter {text!r}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise DataError(f"row filter {text!r}: {value!r} is not a finite number")
        return cls(column, op, number)

    def keeps(self, values: np.ndarray) -> np.ndarray:
        equal = values == self.value
        return equal if self.op == "=" else ~equal

    def __str__(self) -> str:
        return f"{self.column}{self.op}{self.value:g}"


CSV_ENCODING = "utf-8-sig"
"""CSV files are read as UTF-8 (a leading byte-order mark, as spreadsheets write it, is skipped)."""


def _open(path: Path):  # type: ignore[no-untyped-def]
    try:
        return path.open(newline="", encoding=CSV_ENCODING)
    except FileNotFoundError:
        raise DataError(f"CSV file {str(path)!r} not found") from None
    except IsADirectoryError:
        raise DataError(f"CSV file {str(path)!r} is a directory") from None


def check_csv_file(path: Path) -> None:
    """Refuse (DataError) a CSV path that cannot be opened, before any numerics are imported."""
    with _open(path):
        pass


def _not_text(path: Path, exc: UnicodeDecodeError) -> DataError:
    return DataError(
        f"CSV file {str(path)!r} is not UTF-8 text (byte 0x{exc.object[exc.start]:02X} at offset "
        f"{exc.start}): save it as UTF-8 CSV (a run database is exported to CSV with 'pneumo-bench export')"
    )


def read_header(path: Path) -> list[str]:
    try:
        with _open(path) as handle:
            header = next(csv.reader(handle), None)
    except UnicodeDecodeError as exc:
        raise _not_text(path, exc) from None
    if header is None:
        raise DataError(f"CSV file {str(path)!r} is empty (no header row)")
    return [name.strip() for name in header]


def read_columns(path: Path, wanted: list[str]) -> dict[str, np.ndarray]:
    try:
        return _parse_columns(path, wanted)
    except UnicodeDecodeError as exc:
        raise _not_text(path, exc) from None


def _parse_columns(path: Path, wanted: list[str]) -> dict[str, np.ndarray]:
    with _open(path) as handle:
        reader = csv.reader(handle)
        header = [name.strip() for name in next(reader, [])]
        missing = [name for name in wanted if name not in header]
        if missing:
            raise DataError(
                f"CSV file {str(path)!r} has no column {missing[0]!r}; its columns are: {', '.join(header)}"
            )
        index = {name: header.index(name) for name in wanted}
        values: dict[str, list[float]] = {name: [] for name in wanted}
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            for name, col in index.items():
                cell = row[col].strip() if col < len(row) else ""
                try:
                    values[name].append(float(cell))
                except ValueError:
                    shown = cell if cell else "an empty cell"
                    raise DataError(
                        f"CSV file {str(path)!r} line {line_no}, column {name!r}: {shown!r} is not a number"
                    ) from None
    return {name: np.asarray(vals) for name, vals in values.items()}


def load_csv(
    path: str | Path,
    *,
    input_column: str,
    output_column: str,
    ts_s: float,
    time_column: str | None = None,
    split_at_gaps: bool = False,
    time_tolerance: float,
    where: Sequence[RowFilter] = (),
) -> IdentData:
    """The record in ``path``: u from ``input_column``, y from ``output_column``, sampled at ``ts_s``.

    Gaps come from ``time_column`` (or an automatic ``tick``/``time_s`` column); see :func:`make_data`.
    ``where``: keep only the rows every filter keeps, each stretch of them a segment.
    """
    path = Path(path)
    header = read_header(path)
    if time_column is None:
        time_column = next((name for name in (TICK_COLUMN, TIME_COLUMN) if name in header), None)
    wanted = [input_column, output_column] + ([time_column] if time_column else [])
    cols = read_columns(path, list(dict.fromkeys([*wanted, *(f.column for f in where)])))
    gaps: list[IndexGap] = []
    if time_column == TICK_COLUMN:
        ticks = cols[TICK_COLUMN]
        if np.any(ticks != np.round(ticks)):
            raise DataError(f"CSV file {str(path)!r}: column 'tick' holds non-integer device ticks")
        steps = np.diff(ticks)
        period = int(steps[steps > 0].min()) if np.any(steps > 0) else 1
        gaps = gaps_from_ticks(ticks.astype(np.int64), period)
    elif time_column is not None:
        gaps = gaps_from_times(cols[time_column], ts_s, time_tolerance)
    u, y = cols[input_column], cols[output_column]
    bounds: list[IndexGap] = []
    if where:
        keep_mask = np.ones(u.size, dtype=bool)
        for row_filter in where:
            keep_mask &= row_filter.keeps(cols[row_filter.column])
        keep = np.flatnonzero(keep_mask)
        if keep.size == 0:
            shown = " and ".join(str(f) for f in where)
            raise DataError(f"CSV file {str(path)!r}: no row has {shown}")
        gaps, bounds = _kept(keep, gaps)
        u, y = u[keep], y[keep]
    data = make_data(
        u,
        y,
        ts_s,
        gaps=gaps,
        split_at_gaps=split_at_gaps,
        input_name=input_column,
        output_name=output_column,
        output_unit=OUTPUT_UNITS.get(output_column, ""),
        sources=(str(path),),
    )
    return split_segments(data, bounds) if bounds else data


def _kept(keep: np.ndarray, gaps: Sequence[IndexGap]) -> tuple[list[IndexGap], list[IndexGap]]:
    """For the rows ``keep`` (indices, ascending): the gaps between two kept neighbours, re-indexed, and the
    cuts where rows were left out (intended boundaries, no lost sample)."""
    cut = np.flatnonzero(np.diff(keep) > 1)
    bounds = [IndexGap(before=int(i), missing=0) for i in cut]
    index = {int(k): j for j, k in enumerate(keep)}
    kept_gaps = [
        IndexGap(before=index[g.before], missing=g.missing)
        for g in gaps
        if g.before in index and g.before + 1 in index
    ]
    return kept_gaps, bounds


def load_run(
    db_path: str | Path,
    *,
    output: str,
    run_id: int | None = None,
    board: int | None = None,
    period_ticks: int = 1,
    split_at_gaps: bool = False,
    mode: int | None = None,
    skip_ticks: int = 0,
) -> IdentData:
    """The record of one board in a run database: u = applied PWM, y = ``output`` (``position_mm`` or
    ``force_n``), Ts = the run's tick time x ``period_ticks``. Defaults: the last run, its only board.

    With ``mode`` only the samples taken in that board mode are kept (e.g. excitation bursts), each
    stretch of them a segment of its own; lost samples inside a stretch are telemetry gaps as usual.
    ``skip_ticks`` (with ``mode``) leaves out the samples of each stretch's first ``skip_ticks`` device
    ticks, counted from its first sample (a warm-up run in the same mode before the excitation)."""
    if output not in OUTPUT_UNITS:
        raise DataError(f"output {output!r}: expected one of {', '.join(OUTPUT_UNITS)}")
    if skip_ticks < 0 or (skip_ticks and mode is None):
        raise ValueError(f"skip_ticks = {skip_ticks}: 0, or a positive count with a mode")
    with RunStore.open(db_path) as store:
        runs = store.runs()
        if not runs:
            raise DataError(f"run database {str(db_path)!r} holds no run")
        info = store.run(run_id) if run_id is not None else runs[-1]
        boards = store.boards(info.run_id)
        if board is None:
            if len(boards) != 1:
                raise DataError(f"run {info.run_id} has samples of boards {boards}: say which board to fit")
            board = boards[0]
        samples = store.samples(info.run_id, board)
    if not samples:
        raise DataError(f"run {info.run_id} has no samples of board 0x{board:02X}")
    ticks = np.fromiter((s.tick for s in samples), dtype=np.int64, count=len(samples))
    u = np.fromiter((s.pwm for s in samples), dtype=float, count=len(samples))
    y = np.fromiter((getattr(s, output) for s in samples), dtype=float, count=len(samples))
    modes = np.fromiter((s.mode for s in samples), dtype=np.int64, count=len(samples))
    return record_from_arrays(
        ticks,
        u,
        y,
        modes,
        ts_s=info.tick_s * period_ticks,
        output=output,
        period_ticks=period_ticks,
        split_at_gaps=split_at_gaps,
        mode=mode,
        skip_ticks=skip_ticks,
        source=f"{db_path}#run{info.run_id}/board0x{board:02X}",
    )


def record_from_arrays(
    ticks: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    modes: np.ndarray,
    *,
    ts_s: float,
    output: str,
    period_ticks: int = 1,
    split_at_gaps: bool = False,
    mode: int | None = None,
    skip_ticks: int = 0,
    source: str = "",
) -> IdentData:
    """:func:`load_run`'s record from one board's samples as arrays (device ticks, applied PWM, the output,
    the board mode of each sample): the same gaps, mode stretches and skipped ticks."""
    if output not in OUTPUT_UNITS:
        raise DataError(f"output {output!r}: expected one of {', '.join(OUTPUT_UNITS)}")
    if skip_ticks < 0 or (skip_ticks and mode is None):
        raise ValueError(f"skip_ticks = {skip_ticks}: 0, or a positive count with a mode")
    where = source or "the record"
    gaps = gaps_from_ticks(ticks, period_ticks)
    bounds: list[IndexGap] = []
    if mode is not None:
        keep = np.flatnonzero(modes == mode)
        if keep.size == 0:
            raise DataError(f"{where} has no sample in mode {mode}")
        if skip_ticks > 0:
            starts = np.r_[0, np.flatnonzero(np.diff(keep) > 1) + 1]  # each stretch's first sample
            stretch = np.cumsum(np.isin(np.arange(keep.size), starts)) - 1
            keep = keep[ticks[keep] - ticks[keep[starts]][stretch] >= skip_ticks]
            if keep.size == 0:
                raise DataError(
                    f"{where}: no sample in mode {mode} after the first {skip_ticks} ticks of each stretch"
                )
        gaps, bounds = _kept(keep, gaps)  # a change of mode ends a stretch: intended, not a lost sample
        u, y = u[keep], y[keep]
    data = make_data(
        u,
        y,
        ts_s,
        gaps=gaps,
        split_at_gaps=split_at_gaps,
        input_name="pwm",
        output_name=output,
        output_unit=OUTPUT_UNITS[output],
        sources=(source,) if source else (),
    )
    return split_segments(data, bounds) if bounds else data
