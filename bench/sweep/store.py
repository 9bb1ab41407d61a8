"""The sweep's Parquet dataset, written by one writer on the driver (pyarrow, the ``sweep`` extra).

    rows/part-<seq>-<hex>.parquet       one file per batch of rows (:mod:`bench.sweep.rows`)
    traces/task_id=<id>/part-0.parquet  the samples of a task whose traces are kept (hive partitioning)

Every file is written under a temporary name beginning with ``.`` (which pyarrow, DuckDB's globs and
polars skip), flushed to disk, then renamed: a killed driver leaves whole files and perhaps a temporary one,
which the next writer removes. All row files share one schema, so any tool reads the folder as one table;
a batch that brings a metric no earlier row had widens the schema, and the earlier files are rewritten to it
(each the same way: temporary name, rename).
"""

from __future__ import annotations

import os
import re
import secrets
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from bench.records import FieldType
from bench.sweep.rows import FIELDS, METRIC_PREFIX, TRACE_FIELDS, metric_column, param_column

ROWS_DIR = "rows"
TRACES_DIR = "traces"
TEMP_PREFIX = "."
PART_PATTERN = re.compile(r"^part-(?P<seq>[0-9]{6})-[0-9a-f]{8}\.parquet$")

ARROW_TYPES: Mapping[str, pa.DataType] = {
    "string": pa.string(),
    "int64": pa.int64(),
    "float64": pa.float64(),
    "bool": pa.bool_(),
    "timestamp": pa.timestamp("us", tz="UTC"),
    "list<string>": pa.list_(pa.string()),
}
PARAM_TYPES: Mapping[str, pa.DataType] = {
    "float": pa.float64(),
    "int": pa.int64(),
    "str": pa.string(),
    "bool": pa.bool_(),
}
TRACE_TYPES: Mapping[str, pa.DataType] = {
    f.name: pa.int64() if f.type is FieldType.INT else pa.float64() for f in TRACE_FIELDS
}
"""A kept trace's columns (:data:`bench.sweep.rows.TRACE_FIELDS`), typed by the record specification."""


def row_schema(params: Mapping[str, str], metrics: Iterable[str]) -> pa.Schema:
    """The fields of every row, then ``param.<name>`` typed by ``params`` (name -> dtype), the metrics."""
    fields = [pa.field(f.name, ARROW_TYPES[f.type]) for f in FIELDS]
    fields += [pa.field(param_column(name), PARAM_TYPES[dtype]) for name, dtype in params.items()]
    fields += [pa.field(metric_column(name), pa.float64()) for name in metrics]
    return pa.schema(fields)


def _write_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f"{TEMP_PREFIX}{path.name}.{secrets.token_hex(4)}.tmp")
    with tmp.open("wb") as fh:
        pq.write_table(table, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _remove_temporaries(folder: Path) -> int:
    removed = 0
    for p in folder.rglob(f"{TEMP_PREFIX}*.tmp"):
        p.unlink(missing_ok=True)
        removed += 1
    return removed


class RowStore:
    """The rows and traces of one sweep directory. Only the driver writes; anyone may read."""

    def __init__(self, root: Path, params: Mapping[str, str], metrics: Sequence[str]) -> None:
        self.root = Path(root)
        self.rows_dir = self.root / ROWS_DIR
        self.traces_dir = self.root / TRACES_DIR
        self.params = dict(params)
        self.schema = row_schema(self.params, metrics)
        self.removed_temporaries = 0

    @classmethod
    def open(cls, root: Path, params: Mapping[str, str], metrics: Sequence[str]) -> RowStore:
        """The store of ``root`` for writing: leftovers of a killed writer removed, the schema that of the
        files already there when they have metrics beyond ``metrics``."""
        store = cls(root, params, metrics)
        store.rows_dir.mkdir(parents=True, exist_ok=True)
        store.traces_dir.mkdir(parents=True, exist_ok=True)
        store.removed_temporaries = _remove_temporaries(store.rows_dir) + _remove_temporaries(
            store.traces_dir
        )
        for path in store.files():
            extra = [f for f in pq.read_schema(path) if f.name not in store.schema.names]
            for f in extra:
                store.schema = store.schema.append(f)
        return store

    def files(self) -> list[Path]:
        """The row files, in the order they were written."""
        if not self.rows_dir.exists():
            return []
        return sorted(p for p in self.rows_dir.iterdir() if PART_PATTERN.match(p.name))

    def _next_path(self) -> Path:
        seqs = [int(m.group("seq")) for p in self.files() if (m := PART_PATTERN.match(p.name))]
        seq = max(seqs, default=0) + 1
        return self.rows_dir / f"part-{seq:06d}-{secrets.token_hex(4)}.parquet"

    def done_ids(self) -> set[str]:
        """Task ids that have a row."""
        ids: set[str] = set()
        for path in self.files():
            ids.update(pq.read_table(path, columns=["task_id"]).column("task_id").to_pylist())
        return ids

    def write(self, rows: Sequence[Mapping[str, Any]]) -> Path:
        """One batch of rows as one new file (the schema widened first if a row has a new metric)."""
        new = sorted({k for r in rows for k in r if k.startswith(METRIC_PREFIX)} - set(self.schema.names))
        if new:
            self._widen(new)
        columns = {name: [r.get(name) for r in rows] for name in self.schema.names}
        table = pa.table(columns, schema=self.schema)
        path = self._next_path()
        _write_atomic(table, path)
        return path

    def _widen(self, metric_columns: Sequence[str]) -> None:
        for name in metric_columns:
            self.schema = self.schema.append(pa.field(name, pa.float64()))
        for path in self.files():
            table = pq.read_table(path)
            for f in self.schema:
                if f.name not in table.column_names:
                    table = table.append_column(f, pa.nulls(table.num_rows, f.type))
            _write_atomic(table.select(self.schema.names).cast(self.schema), path)

    def write_trace(self, task_id: str, traces: Mapping[str, Mapping[str, Any]]) -> Path:
        """The samples of one task (run name -> columns) as its partition of ``traces/``."""

        runs = list(traces.items())
        columns: dict[str, Any] = {
            "run": pa.array([name for name, data in runs for _ in range(len(data["time_s"]))], pa.string())
        }
        kept = [c for c in TRACE_TYPES if all(c in data for _, data in runs)]
        for c in kept:
            arrow_type = TRACE_TYPES[c]
            if arrow_type == pa.int64():  # a field an older database lacks reads as NaN: 0 in an integer
                parts = [
                    np.nan_to_num(np.asarray(data[c], dtype=np.float64)).astype(np.int64) for _, data in runs
                ]
            else:
                parts = [np.asarray(data[c], dtype=np.float64) for _, data in runs]
            columns[c] = pa.array(np.concatenate(parts) if parts else np.zeros(0), arrow_type)
        schema = pa.schema([pa.field("run", pa.string()), *(pa.field(c, TRACE_TYPES[c]) for c in kept)])
        folder = self.traces_dir / f"task_id={task_id}"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "part-0.parquet"
        _write_atomic(pa.table(columns, schema=schema), path)
        return path

    def read(self) -> pa.Table:
        """Every row (an empty table of the schema when there is none)."""
        files = self.files()
        if not files:
            return self.schema.empty_table()
        return pa.concat_tables([pq.read_table(p).cast(self.schema) for p in files])


def read_rows(root: Path) -> pa.Table:
    """The rows of the sweep directory ``root`` as one table (every file already shares the schema)."""
    files = sorted(p for p in (Path(root) / ROWS_DIR).glob("part-*.parquet") if PART_PATTERN.match(p.name))
    if not files:
        return pa.table({})
    return pa.concat_tables([pq.read_table(p) for p in files], promote_options="default")


def read_traces(root: Path, task_id: str | None = None) -> pa.Table:
    """The kept samples (all tasks, or one), with the task id as a column."""
    import pyarrow.dataset as ds

    folder = Path(root) / TRACES_DIR
    if not folder.exists() or not any(folder.iterdir()):
        return pa.table({})
    # the partition key is a hex string, which hive discovery could take for a number
    partitioning = ds.partitioning(pa.schema([pa.field("task_id", pa.string())]), flavor="hive")
    # traces written by an earlier version may lack a field or type it otherwise (pwm was float64): the
    # partitions' schemas are unified, a missing column reads as null
    files = sorted(folder.glob("task_id=*/part-*.parquet"))
    schema = pa.unify_schemas([pq.read_schema(f) for f in files], promote_options="permissive")
    schema = schema.append(pa.field("task_id", pa.string()))
    dataset = ds.dataset(folder, schema=schema, format="parquet", partitioning=partitioning)
    if task_id is None:
        return dataset.to_table()
    return dataset.to_table(filter=ds.field("task_id") == task_id)
