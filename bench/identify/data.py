"""Input/output records for identification: validation, telemetry gaps, estimation/validation split.

The input u is the PWM the board applied (telemetry ``pwm``), the output y the position (mm) or force (N).
Samples are equally spaced at ``ts_s``; a record with lost samples is never fitted across the gap
(an ARX regressor row spanning it would pair outputs with the wrong inputs): it is refused, or split into
contiguous segments on request, each segment contributing its own regressor rows.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from bench.identify.errors import DataError, TelemetryGapError
from bench.identify.options import DETRENDS


@dataclass(frozen=True)
class IndexGap:
    """Samples are missing between index ``before`` and ``before + 1`` of the arrays: ``missing`` of them
    (the record stream's gap, with its device ticks, is :class:`bench.records.Gap`)."""

    before: int
    missing: int


@dataclass(frozen=True)
class Segment:
    """One contiguous, equally spaced stretch of input u (PWM) and output y."""

    u: np.ndarray
    y: np.ndarray

    def __len__(self) -> int:
        return int(self.u.size)


@dataclass(frozen=True)
class IdentData:
    """A record for identification: one or more contiguous segments sharing Ts, names and sources."""

    segments: tuple[Segment, ...]
    ts_s: float
    input_name: str = "pwm"
    output_name: str = "y"
    output_unit: str = ""
    sources: tuple[str, ...] = field(default=())

    @property
    def n_samples(self) -> int:
        """Total samples over all segments."""
        return sum(len(seg) for seg in self.segments)


def _as_signal(name: str, values: Sequence[float] | np.ndarray) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1:
        raise DataError(f"{name} must be one-dimensional, got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise DataError(
            f"{name} holds {bad.size} NaN or infinite value(s), the first at sample {int(bad[0])}: "
            "clean or cut the record before fitting"
        )
    return arr


def check_ts(ts_s: float) -> float:
    """Ts must be a positive finite number of seconds."""
    value = float(ts_s)
    if not (np.isfinite(value) and value > 0.0):
        raise DataError(f"sample time ts = {ts_s!r} s: must be positive")
    return value


def gaps_from_ticks(ticks: Sequence[int] | np.ndarray, period_ticks: int = 1) -> list[IndexGap]:
    """Gaps in a record sampled every ``period_ticks`` device ticks (the device tick is the time base).

    Raises DataError for ticks that do not increase or are off the period grid.
    """
    arr = np.asarray(ticks, dtype=np.int64)
    if arr.size < 2:
        return []
    step = np.diff(arr)
    if np.any(step <= 0):
        first = int(np.flatnonzero(step <= 0)[0])
        raise DataError(
            f"device ticks do not increase at sample {first + 1} ({arr[first]} -> {arr[first + 1]})"
        )
    off_grid = np.flatnonzero(step % period_ticks)
    if off_grid.size:
        first = int(off_grid[0])
        raise DataError(
            f"device ticks {arr[first]} -> {arr[first + 1]} are not a multiple of the sample period "
            f"{period_ticks} ticks"
        )
    idx = np.flatnonzero(step > period_ticks)
    return [IndexGap(before=int(i), missing=int(step[i] // period_ticks - 1)) for i in idx]


def gaps_from_times(time_s: Sequence[float] | np.ndarray, ts_s: float, tolerance: float) -> list[IndexGap]:
    """Gaps in a record with a time column: a step longer than (1 + tolerance) Ts is a gap.

    Raises DataError for times that do not increase or steps shorter than (1 - tolerance) Ts.
    """
    ts_s = check_ts(ts_s)
    arr = _as_signal("time column", time_s)
    if arr.size < 2:
        return []
    step = np.diff(arr)
    short = np.flatnonzero(step < (1.0 - tolerance) * ts_s)
    if short.size:
        first = int(short[0])
        raise DataError(
            f"time column steps from {arr[first]!r} to {arr[first + 1]!r} s at sample {first + 1}, "
            f"less than the sample time {ts_s} s: wrong --ts, or duplicated rows"
        )
    idx = np.flatnonzero(step > (1.0 + tolerance) * ts_s)
    return [IndexGap(before=int(i), missing=round(step[i] / ts_s) - 1) for i in idx]


def make_data(
    u: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    ts_s: float,
    *,
    gaps: Sequence[IndexGap] = (),
    split_at_gaps: bool = False,
    input_name: str = "pwm",
    output_name: str = "y",
    output_unit: str = "",
    sources: Sequence[str] = (),
) -> IdentData:
    """Validate signals and build an :class:`IdentData`.

    Raises DataError for different lengths or NaN, and :class:`TelemetryGapError` when ``gaps`` is not
    empty and ``split_at_gaps`` is False; with it True the record becomes one segment per contiguous run.
    """
    u_arr = _as_signal(f"input {input_name!r}", u)
    y_arr = _as_signal(f"output {output_name!r}", y)
    if u_arr.size != y_arr.size:
        raise DataError(
            f"input {input_name!r} has {u_arr.size} samples but output {output_name!r} has {y_arr.size}"
        )
    ts_s = check_ts(ts_s)
    gaps = sorted(gaps, key=lambda g: g.before)
    if gaps and not split_at_gaps:
        lost = sum(g.missing for g in gaps)
        where = ", ".join(f"after sample {g.before} ({g.missing} lost)" for g in gaps[:3])
        more = f" and {len(gaps) - 3} more" if len(gaps) > 3 else ""
        raise TelemetryGapError(
            f"the record has {len(gaps)} telemetry gap(s), {lost} sample(s) lost: {where}{more}; "
            "refusing to fit across a gap (ask to split the record at the gaps)"
        )
    bounds = [0, *(g.before + 1 for g in gaps), u_arr.size]
    segments = tuple(
        Segment(u=u_arr[lo:hi], y=y_arr[lo:hi]) for lo, hi in itertools.pairwise(bounds) if hi > lo
    )
    return IdentData(
        segments=segments,
        ts_s=ts_s,
        input_name=input_name,
        output_name=output_name,
        output_unit=output_unit,
        sources=tuple(sources),
    )


def max_lag(na: int, nb: int, nk: int) -> int:
    """Samples consumed before the first regressor row of eq (1): max(na, nb + nk - 1)."""
    return max(na, nb + nk - 1)


def check_fittable(data: IdentData, na: int, nb: int, nk: int) -> int:
    """Refuse data a structure [na nb nk] cannot be fitted to; return the number of regressor rows.

    Needs more regressor rows than parameters d = na + nb (so that V and FPE, eq 2-3, exist), a non-constant
    input and a non-constant output.
    """
    lag = max_lag(na, nb, nk)
    rows = sum(max(len(seg) - lag, 0) for seg in data.segments)
    d = na + nb
    if rows <= d:
        raise DataError(
            f"too few samples for structure {na}-{nb}-{nk}: {data.n_samples} sample(s) give {rows} regressor "
            f"row(s), it needs more than d = na + nb = {d} (and many more for a useful fit)"
        )
    u_all = np.concatenate([seg.u for seg in data.segments])
    if np.ptp(u_all) == 0.0:
        raise DataError(
            f"input {data.input_name!r} is constant ({u_all[0]:g}): it excites nothing, nothing to fit"
        )
    y_all = np.concatenate([seg.y for seg in data.segments])
    if np.ptp(y_all) == 0.0:
        raise DataError(f"output {data.output_name!r} is constant ({y_all[0]:g}): nothing to identify")
    return rows


def split_estimation_validation(data: IdentData, estimation_fraction: float) -> tuple[IdentData, IdentData]:
    """The first ``estimation_fraction`` of the samples for estimation, the rest kept for validation
    (the paper reserves part of the data, Section 2). A segment straddling the cut is cut in two."""
    if not 0.0 < estimation_fraction < 1.0:
        raise DataError(f"estimation fraction {estimation_fraction!r}: must be strictly between 0 and 1")
    cut = round(data.n_samples * estimation_fraction)
    est: list[Segment] = []
    val: list[Segment] = []
    start = 0
    for seg in data.segments:
        end = start + len(seg)
        if end <= cut:
            est.append(seg)
        elif start >= cut:
            val.append(seg)
        else:
            k = cut - start
            est.append(Segment(u=seg.u[:k], y=seg.y[:k]))
            val.append(Segment(u=seg.u[k:], y=seg.y[k:]))
        start = end
    if not est or not val:
        raise DataError(
            f"estimation fraction {estimation_fraction} leaves no estimation or no validation data"
        )
    common = {
        "ts_s": data.ts_s,
        "input_name": data.input_name,
        "output_name": data.output_name,
        "output_unit": data.output_unit,
        "sources": data.sources,
    }
    return IdentData(segments=tuple(est), **common), IdentData(segments=tuple(val), **common)


def operating_point(data: IdentData, detrend: str) -> tuple[float, float]:
    """(u_offset, y_offset) of ``data`` for the operating-point treatment ``detrend``: ``mean`` the means of
    input and output (MATLAB ``getTrend``/``detrend(data, 0)``), ``initial`` the first output sample,
    ``none`` and ``bias`` nothing (``bias`` estimates an input bias with each model instead)."""
    if detrend not in DETRENDS:
        raise DataError(f"detrend {detrend!r}: expected one of {', '.join(DETRENDS)}")
    if detrend == "initial":
        return 0.0, float(data.segments[0].y[0])
    if detrend == "mean":
        n = data.n_samples
        return (
            float(sum(seg.u.sum() for seg in data.segments) / n),
            float(sum(seg.y.sum() for seg in data.segments) / n),
        )
    return 0.0, 0.0


def remove_operating_point(
    data: IdentData, detrend: str, reference: IdentData | None = None
) -> tuple[IdentData, float, float]:
    """(record with the operating point removed, u_offset, y_offset): the model then relates
    y - y_offset to u - u_offset. The offsets are those of ``reference`` (the estimation data, so that the
    validation data is treated with the operating point the model was estimated at, never its own), or of
    ``data`` itself when no reference is given."""
    u_offset, y_offset = operating_point(data if reference is None else reference, detrend)
    if u_offset == 0.0 and y_offset == 0.0:
        return data, 0.0, 0.0
    segments = tuple(Segment(u=seg.u - u_offset, y=seg.y - y_offset) for seg in data.segments)
    return (
        IdentData(
            segments=segments,
            ts_s=data.ts_s,
            input_name=data.input_name,
            output_name=data.output_name,
            output_unit=data.output_unit,
            sources=data.sources,
        ),
        u_offset,
        y_offset,
    )


def split_segments(data: IdentData, cuts: Sequence[IndexGap]) -> IdentData:
    """``data`` with its segments also cut after each ``cut.before`` (an index over all samples in order):
    intended boundaries such as a change of board mode, not lost samples."""
    positions = sorted({c.before + 1 for c in cuts})
    out: list[Segment] = []
    start = 0
    for seg in data.segments:
        end = start + len(seg)
        inner = [p - start for p in positions if start < p < end]
        for lo, hi in itertools.pairwise([0, *inner, len(seg)]):
            out.append(Segment(u=seg.u[lo:hi], y=seg.y[lo:hi]))
        start = end
    return IdentData(
        segments=tuple(out),
        ts_s=data.ts_s,
        input_name=data.input_name,
        output_name=data.output_name,
        output_unit=data.output_unit,
        sources=data.sources,
    )
