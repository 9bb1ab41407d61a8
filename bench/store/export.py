"""CSV export of a run database, for people and spreadsheets.

Per run: ``<stem>-run<id>.csv`` (every sample, columns as the samples table), ``<stem>-run<id>-gaps.csv``
(the lost-sample ranges; a header only when nothing was lost) and ``<stem>-run<id>-meta.json`` (the run
row with its metadata and its events). Files are written next to the database unless ``out_dir`` is given.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict
from pathlib import Path

from bench.errors import StoreError
from bench.store.run_store import RunStore
from bench.store.schema import GAP_COLUMNS, SAMPLE_COLUMNS


def export_run_csv(store: RunStore, run_id: int, out_dir: Path) -> list[Path]:
    """Write the three files of one run into ``out_dir``; return their paths."""
    info = store.run(run_id)
    stem = f"{store.path.stem}-run{run_id}"
    samples_path = out_dir / f"{stem}.csv"
    gaps_path = out_dir / f"{stem}-gaps.csv"
    meta_path = out_dir / f"{stem}-meta.json"
    with samples_path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(SAMPLE_COLUMNS)
        writer.writerows(csv_row(sample) for sample in store.iter_samples(run_id))
    with gaps_path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(GAP_COLUMNS)
        writer.writerows(csv_row(gap) for gap in store.gaps(run_id))
    meta = asdict(info)
    meta["interrupted"] = info.status == "started"
    meta["samples"] = store.sample_count(run_id)
    meta["events"] = [event._asdict() for event in store.events(run_id)]
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return [samples_path, gaps_path, meta_path]


def csv_row(record: tuple[object, ...]) -> list[object]:
    """A stored row's values: floats in full precision (``repr``), a missing value as an empty cell."""
    return ["" if v is None else repr(v) if isinstance(v, float) else v for v in record]


def export_database_csv(db_path: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Export every run of the database at ``db_path``; return the files written.

    Refuses a path that is not a run database, and an ``out_dir`` that is a file.
    """
    db_path = Path(db_path)
    target = Path(out_dir) if out_dir is not None else db_path.parent
    if target.exists() and not target.is_dir():
        raise StoreError(f"export directory {str(target)!r} is a file")
    with RunStore.open(db_path) as store:
        runs = store.runs()
        target.mkdir(parents=True, exist_ok=True)
        written: list[Path] = []
        for info in runs:
            written.extend(export_run_csv(store, info.run_id, target))
    return written
