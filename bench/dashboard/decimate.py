"""Min/max decimation of one board's samples to the pixel columns a plot shows (pure numpy, no I/O).

A bucket is ``bucket_ticks`` device ticks wide and aligned on absolute ticks (bucket ``k`` holds ticks
``k * bucket_ticks .. (k + 1) * bucket_ticks - 1``), so a bucket computed once never changes when the
window scrolls: the server sends each complete bucket once, and a page that reconnects asks again only for
the buckets it missed. Each bucket carries its sample count, so a page (and a test) can tell a complete
bucket from one with lost samples, and the min and max of each plotted signal, so a peak narrower than a
pixel still shows. Setpoints and the mode are step signals: a bucket keeps their last value.

The same buckets come from the run database for ranges older than the server's buffer
(:func:`bucket_sql`), so a plot is identical whichever of the two filled it.
"""

from __future__ import annotations

from typing import Final

import numpy as np

TICK, RX, POSITION, FORCE, PWM, SETPOINT, MODE, STATUS, FAULTS = range(9)
"""Columns of a board's sample array (one float64 row per sample): device tick, host receive time (Unix s),
then the sample's fields."""
COLUMNS: Final = 9

BUCKET_FIELDS: Final[tuple[str, ...]] = (
    "k",
    "n",
    "position_min",
    "position_max",
    "force_min",
    "force_max",
    "pwm_min",
    "pwm_max",
    "setpoint",
    "mode",
)
"""What one bucket holds, in the order the websocket sends it (a list per bucket)."""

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
    for col, at in ((POSITION, 2), (FORCE, 4), (PWM, 6)):
        values = part[:, col]
        out[:, at] = np.minimum.reduceat(values, starts)
        out[:, at + 1] = np.maximum.reduceat(values, starts)
    last = ends - 1
    out[:, 8] = part[last, SETPOINT]
    out[:, 9] = part[last, MODE]
    return _wire(out)


def _wire(out: np.ndarray) -> list[list[float]]:
    rounded = np.round(out, _DIGITS)
    rows: list[list[float]] = rounded.tolist()
    for row in rows:  # integers stay integers in the JSON (k, n, pwm, mode)
        row[0] = int(row[0])
        row[1] = int(row[1])
        row[6] = int(row[6])
        row[7] = int(row[7])
        row[9] = int(row[9])
    return rows


def bucket_sql(bucket_ticks: int) -> str:
    """The same buckets from a run database's samples table (named parameters ``run``, ``board``, ``t0``
    and ``t1``, the end tick exclusive, and ``off``, the board's timeline offset: buckets are numbered on
    timeline ticks, ``tick + off``, and ``t0``/``t1`` are timeline ticks too), one row per non-empty bucket
    in :data:`BUCKET_FIELDS` order, k ascending. The last setpoint and mode of a bucket are read from its
    last sample (found by primary key)."""
    b = int(bucket_ticks)
    if b < 1:
        raise ValueError(f"bucket_ticks must be >= 1, got {bucket_ticks}")
    return (
        f"WITH b AS (SELECT (tick + :off) / {b} AS k, COUNT(*) AS n, MIN(position_mm) AS p0, "
        "MAX(position_mm) AS p1, MIN(force_n) AS f0, MAX(force_n) AS f1, MIN(pwm) AS w0, MAX(pwm) AS w1, "
        "MAX(tick) AS last FROM samples WHERE run_id = :run AND board = :board AND tick >= :t0 - :off "
        "AND tick < :t1 - :off GROUP BY k) "
        "SELECT b.k, b.n, b.p0, b.p1, b.f0, b.f1, b.w0, b.w1, s.setpoint, s.mode FROM b JOIN samples s "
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
