"""Min/max decimation of one board's samples to the pixel columns a plot shows (pure numpy, no I/O).

A bucket is ``bucket_ticks`` device ticks wide and aligned on absolute ticks (bucket ``k`` holds ticks
``k * bucket_ticks .. (k + 1) * bucket_ticks - 1``), so a bucket computed once never changes when the
window scrolls: the server sends each complete bucket once, and a page that reconnects asks again only for
the buckets it missed. Each bucket carries its sample count, so a page (and a test) can tell a complete
bucket from one with lost samples, and the min and max of each plotted signal, so a peak narrower than a
pixel still shows; step signals (setpoints, the mode, status bits) keep their last value. Which fields, and
how each is reduced, comes from the record specification (``live`` of :data:`bench.records.SAMPLE_FIELDS`).

The same buckets come from the run database for ranges older than the server's buffer
(:func:`bucket_sql`), so a plot is identical whichever of the two filled it.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from bench.records import LIVE_LAST, LIVE_MINMAX, SAMPLE_FIELDS, FieldType

LIVE_FIELDS: Final = tuple(f for f in SAMPLE_FIELDS if f.live)
"""The sample fields the live view carries (the record specification's ``live`` reduction says how)."""

RAW_COLUMNS: Final[tuple[str, ...]] = ("tick", "rx", *(f.name for f in LIVE_FIELDS))
"""Columns of a board's sample array (one float64 row per sample) and of a raw row on the websocket: device
tick, host receive time (Unix s; ms on the wire), then :data:`LIVE_FIELDS`."""
COLUMN: Final[dict[str, int]] = {name: i for i, name in enumerate(RAW_COLUMNS)}
TICK: Final = COLUMN["tick"]
RX: Final = COLUMN["rx"]
MODE: Final = COLUMN["mode"]
FAULTS: Final = COLUMN["faults"]
COLUMNS: Final = len(RAW_COLUMNS)


def _bucket_fields() -> tuple[str, ...]:
    names = ["k", "n"]
    for f in LIVE_FIELDS:
        names += [f"{f.name}_min", f"{f.name}_max"] if f.live == LIVE_MINMAX else [f.name]
    return tuple(names)


BUCKET_FIELDS: Final[tuple[str, ...]] = _bucket_fields()
"""What one bucket holds, in the order the websocket sends it (a list per bucket): its number and sample
count, then per live field its min and max (``LIVE_MINMAX``) or its last value (``LIVE_LAST``)."""
_MINMAX: Final = tuple(
    (COLUMN[f.name], BUCKET_FIELDS.index(f"{f.name}_min")) for f in LIVE_FIELDS if f.live == LIVE_MINMAX
)
_LAST: Final = tuple(
    (COLUMN[f.name], BUCKET_FIELDS.index(f.name)) for f in LIVE_FIELDS if f.live == LIVE_LAST
)
_INT_NAMES: Final = frozenset(
    name
    for f in LIVE_FIELDS
    if f.type is FieldType.INT
    for name in (f.name, f"{f.name}_min", f"{f.name}_max")
)
_INT_AT: Final = tuple(i for i, name in enumerate(BUCKET_FIELDS) if name in {"k", "n"} | _INT_NAMES)
"""Bucket values that stay integers in the JSON (k, n and the integer fields)."""

_DIGITS: Final = 3
"""Decimals kept on the wire: position has 0.01 mm resolution, force about 0.1 N."""


def bucket_ticks_for(window_ticks: int, width_px: int) -> int:
    """Ticks per bucket so that a window of ``window_ticks`` fills about ``width_px`` pixel columns."""
    if window_ticks < 1 or width_px < 1:
        raise ValueError(f"window and width must be positive, got {window_ticks} ticks, {width_px} px")
    return max(1, round(window_ticks / width_px))


def buckets(rows: np.ndarray, bucket_ticks: int, first_k: int, end_k: int) -> list[list[float]]:
    """Buckets ``first_k <= k < end_k`` of ``rows`` (sample rows in tick order, columns as above) that hold
    at least one sample; empty buckets are left out (the page draws them as gaps)."""
    if bucket_ticks < 1:
        raise ValueError(f"bucket_ticks must be >= 1, got {bucket_ticks}")
    if end_k <= first_k or len(rows) == 0:
        return []
    ticks = rows[:, TICK]
    lo = int(np.searchsorted(ticks, first_k * bucket_ticks, side="left"))
    hi = int(np.searchsorted(ticks, end_k * bucket_ticks, side="left"))
    if hi <= lo:
        return []
    part = rows[lo:hi]
    ks = np.floor_divide(part[:, TICK], bucket_ticks).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    ends = np.r_[starts[1:], len(ks)]
    out = np.empty((len(starts), len(BUCKET_FIELDS)), dtype=np.float64)
    out[:, 0] = ks[starts]
    out[:, 1] = ends - starts
    for col, at in _MINMAX:
        values = part[:, col]
        out[:, at] = np.minimum.reduceat(values, starts)
        out[:, at + 1] = np.maximum.reduceat(values, starts)
    last = ends - 1
    for col, at in _LAST:
        out[:, at] = part[last, col]
    return _wire(out)


def _wire(out: np.ndarray) -> list[list[float]]:
    rounded = np.round(out, _DIGITS)
    rows: list[list[float]] = rounded.tolist()
    for row in rows:  # integers stay integers in the JSON
        for at in _INT_AT:
            row[at] = int(row[at])
    return rows


def bucket_sql(bucket_ticks: int, stored: frozenset[str] | None = None) -> str:
    """The same buckets from a run database's samples table (named parameters ``run``, ``board``, ``t0``
    and ``t1``, the end tick exclusive, and ``off``, the board's timeline offset: buckets are numbered on
    timeline ticks, ``tick + off``, and ``t0``/``t1`` are timeline ticks too), one row per non-empty bucket
    in :data:`BUCKET_FIELDS` order, k ascending. The last values of a bucket are read from its last sample
    (found by primary key). ``stored``: the samples table's columns, when a field may be missing from it (a
    database written before the field was added): it reads as 0."""
    b = int(bucket_ticks)
    if b < 1:
        raise ValueError(f"bucket_ticks must be >= 1, got {bucket_ticks}")

    def column(name: str, table: str = "") -> str:
        return f"{table}{name}" if stored is None or name in stored else "0"

    aggregates, selected = [], []
    for f in LIVE_FIELDS:
        if f.live == LIVE_MINMAX:
            aggregates.append(f"MIN({column(f.name)}) AS {f.name}_min, MAX({column(f.name)}) AS {f.name}_max")
            selected += [f"b.{f.name}_min", f"b.{f.name}_max"]
        else:
            selected.append(column(f.name, "s."))
    return (
        f"WITH b AS (SELECT (tick + :off) / {b} AS k, COUNT(*) AS n, {', '.join(aggregates)}, "
        "MAX(tick) AS last FROM samples WHERE run_id = :run AND board = :board AND tick >= :t0 - :off "
        "AND tick < :t1 - :off GROUP BY k) "
        f"SELECT b.k, b.n, {', '.join(selected)} FROM b JOIN samples s "
        "ON s.run_id = :run AND s.board = :board AND s.tick = b.last ORDER BY b.k"
    )


def sql_rows_to_buckets(rows: list[tuple[float, ...]]) -> list[list[float]]:
    """Rows of :func:`bucket_sql` as wire buckets."""
    if not rows:
        return []
    out = np.asarray([row[: len(BUCKET_FIELDS)] for row in rows], dtype=np.float64)
    return _wire(out)


def minmax_series(
    x: np.ndarray, columns: list[np.ndarray], points: int
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Decimate ``columns`` sampled at ``x`` (ascending) to at most ``points`` points: ``points // 2``
    equal spans of x, each drawn as its min (at the span's first sample) and its max (at its last); NaN is
    ignored unless a span holds nothing else, an empty span is left out. Up to ``points`` samples come back
    as they are."""
    if points < 2:
        raise ValueError(f"points must be >= 2, got {points}")
    if len(x) <= points:
        return x, columns
    spans = points // 2
    edges = np.linspace(x[0], x[-1], spans + 1)
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, spans - 1)
    starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
    ends = np.r_[starts[1:], len(x)]
    out_x = np.empty(2 * len(starts))
    out_x[0::2] = x[starts]
    out_x[1::2] = x[ends - 1]
    out_cols = []
    for values in columns:
        pair = np.empty(2 * len(starts))
        pair[0::2] = np.fmin.reduceat(values, starts)
        pair[1::2] = np.fmax.reduceat(values, starts)
        out_cols.append(pair)
    return out_x, out_cols
