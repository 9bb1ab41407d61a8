"""The Parquet writer: whole files under temporary names, one schema for every file, readable by any tool."""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from bench.sweep.rows import FIELDS
from bench.sweep.store import RowStore, read_rows, read_traces

PARAMS = {"plant.cylinder.bore_mm": "float", "gains.position.n": "int", "registers.CONTROL_LAW": "str"}


def row(index: int, metrics: dict[str, float] | None = None) -> dict[str, Any]:
    now = datetime(2025, 1, 1, tzinfo=UTC)
    out: dict[str, Any] = {f.name: None for f in FIELDS}
    out.update(
        task_id=f"id{index:04d}",
        index=index,
        seed=index,
        status="completed" if metrics else "failed",
        reason="" if metrics else "boom",
        passed=bool(metrics) or None,
        failed_criteria=[],
        attempts=1,
        started_at=now,
        finished_at=now,
        wall_s=1.0,
    )
    out.update(
        {
            "param.plant.cylinder.bore_mm": 16.0,
            "param.gains.position.n": 2,
            "param.registers.CONTROL_LAW": "paper",
        }
    )
    out.update({f"metric.{k}": v for k, v in (metrics or {}).items()})
    return out


def test_rows_written_in_batches_read_back_as_one_table(tmp_path: Path) -> None:
    store = RowStore.open(tmp_path, PARAMS, ["a.settling_s"])
    store.write([row(0, {"a.settling_s": 0.5}), row(1, {"a.settling_s": math.nan})])
    store.write([row(2)])
    table = read_rows(tmp_path)
    assert table.num_rows == 3 and store.done_ids() == {"id0000", "id0001", "id0002"}
    assert table.column("param.gains.position.n").type == "int64"
    values = table.column("metric.a.settling_s").to_pylist()
    assert values[0] == 0.5 and math.isnan(values[1]) and values[2] is None
    # any reader of a folder of Parquet files sees the same
    assert ds.dataset(tmp_path / "rows").to_table().num_rows == 3


def test_a_new_metric_widens_every_file_to_one_schema(tmp_path: Path) -> None:
    store = RowStore.open(tmp_path, PARAMS, [])
    store.write([row(0)])  # a failed task first: no metrics at all
    store.write([row(1, {"a.settling_s": 0.7})])
    schemas = {str(pq.read_schema(p)) for p in store.files()}
    assert len(schemas) == 1 and "metric.a.settling_s" in next(iter(schemas))
    # the first file alone (as pandas.read_parquet(dir) takes the first file's schema) has the column
    assert pq.read_table(store.files()[0]).column("metric.a.settling_s").to_pylist() == [None]
    reopened = RowStore.open(tmp_path, PARAMS, [])
    assert "metric.a.settling_s" in reopened.schema.names


def test_a_killed_writers_temporary_file_is_invisible_and_removed(tmp_path: Path) -> None:
    store = RowStore.open(tmp_path, PARAMS, [])
    store.write([row(0)])
    leftover = tmp_path / "rows" / ".part-000002-0000abcd.parquet.1234abcd.tmp"
    leftover.write_bytes(b"PAR1 half a file")
    assert read_rows(tmp_path).num_rows == 1
    assert ds.dataset(tmp_path / "rows").to_table().num_rows == 1  # readers skip dot-files
    reopened = RowStore.open(tmp_path, PARAMS, [])
    assert reopened.removed_temporaries == 1 and not leftover.exists()


def test_traces_are_partitioned_by_task_id(tmp_path: Path) -> None:
    store = RowStore.open(tmp_path, PARAMS, [])
    t = np.arange(5) * 0.01
    run = {"time_s": t, "position_mm": t * 2, "force_n": t, "pwm": t, "setpoint": t, "mode": np.ones(5)}
    store.write_trace("0123456789", {"pstep": run, "fstep": run})
    store.write_trace("abcdef0123", {"pstep": run})
    one = read_traces(tmp_path, "0123456789")
    assert one.num_rows == 10 and set(one.column("run").to_pylist()) == {"pstep", "fstep"}
    assert read_traces(tmp_path).num_rows == 15
    assert read_traces(tmp_path).column("task_id").type == "string"  # a digits-only id stays a string


def test_docs_list_every_field_of_a_row() -> None:
    text = (Path(__file__).resolve().parents[2] / "docs" / "sweeps.md").read_text()
    table = text[text.index("## What a row holds") : text.index("## Reading the results")]
    listed = [line.split("|")[1].strip().strip("`") for line in table.splitlines() if line.startswith("| `")]
    assert listed == [f.name for f in FIELDS]
