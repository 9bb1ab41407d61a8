"""PNG figures like the paper's 12-18: responses with their setpoint and control signal, and Table 3's
deflection against ks with the theory line m g / ks (matplotlib, Agg backend, no display needed).

As in the paper, simulation and experiment share one axis (same scale), the paper's own values are marked
where it gives them (its settling times on the step figures, its ks on the stiffness figure, its target, its
Table 3 deflections), and a signal that dithers (the valves' PWM, the force between two ADC counts) is drawn
as its mean over a short window inside its min-max envelope rather than as a solid band of lines.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bench.report import paper_data
from bench.report.analysis import DeflectionRow, step_of_run
from bench.report.metrics import SETTLING_BAND, MetricError
from bench.report.paper_data import TABLE3_GRAVITY_M_S2
from bench.report.runs import RunData
from bench.report.statements import APPROACH_FRACTION, TARGET_STEP_EVENT, approach_time_s
from bench.report.style import COLORS, DITHER_EXTREMA_FRACTION, DITHER_WINDOW_S, STYLES
from protocol.constants import PWM_MAX, TICK_PERIOD_S

FIGURE_DPI: int = 100
"""Resolution of the report's PNG figures."""

PNG_COMPRESS_LEVEL: int = 1
"""zlib level of the PNG files: level 1 encodes several times faster than Pillow's default 6 and the
files (lines on white) grow by only a fraction."""

PWM_AXIS_MARGIN: float = 1.06
"""Control-signal axes span +-PWM_MAX times this, so a saturated signal stays visible."""

THEORY_LINE_POINTS: int = 200
"""Points of the m g / ks curve in Figure 18."""

PWM_AXIS = (-PWM_MAX * PWM_AXIS_MARGIN, PWM_MAX * PWM_AXIS_MARGIN)
"""Control-signal axes always span the whole PWM range, so figures compare at a glance."""

MARGINS_IN = {"left": 0.85, "right": 0.25, "bottom": 0.55, "top": 0.4}
"""Fixed margins of every figure (inches): room for the tick labels, an axis label and a title. A fixed
layout costs nothing to solve; matplotlib's constrained layout took about a quarter of the report's time."""

GAP_IN = {"row": 0.75, "row_shared": 0.25, "col": 0.9, "col_shared": 0.45}
"""Fixed gaps between panels (inches): below a row, its tick labels, x label and the next row's title
(only a margin when the column shares its x axis: the figures then title the top row alone); beside a
panel, the y tick labels and label (less when the row shares its y axis: no tick labels inside)."""

UNITS = {"position": ("position (mm)", "position_mm"), "force": ("force (N)", "force_n")}


def _subplots(
    nrows: int, ncols: int, figsize: tuple[float, float], **kwargs: object
) -> tuple[plt.Figure, Any]:
    """``plt.subplots`` on a fixed layout (:data:`MARGINS_IN`, :data:`GAP_IN`) instead of a solved one."""
    width, height = figsize
    m = MARGINS_IN
    col_gap = GAP_IN["col_shared"] if kwargs.get("sharey") in (True, "row", "all") else GAP_IN["col"]
    row_gap = GAP_IN["row_shared"] if kwargs.get("sharex") in (True, "col", "all") else GAP_IN["row"]
    axes_w = (width - m["left"] - m["right"] - (ncols - 1) * col_gap) / ncols
    axes_h = (height - m["bottom"] - m["top"] - (nrows - 1) * row_gap) / nrows
    grid = {
        "left": m["left"] / width,
        "right": 1.0 - m["right"] / width,
        "bottom": m["bottom"] / height,
        "top": 1.0 - m["top"] / height,
        "wspace": col_gap / axes_w,
        "hspace": row_gap / axes_h,
    }
    ratios = kwargs.pop("height_ratios", None)
    if ratios is not None:
        grid["height_ratios"] = ratios
    return plt.subplots(nrows, ncols, figsize=figsize, gridspec_kw=grid, **kwargs)  # type: ignore[arg-type]


def _first(runs: Sequence[RunData], experiment: str, column: str) -> RunData | None:
    for r in runs:
        if r.experiment == experiment and r.column == column and r.completed and r.time_s.size:
            return r
    return None


def _label(r: RunData) -> str:
    return f"{r.column} ({r.plant})" if r.plant else r.column


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=FIGURE_DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    plt.close(fig)
    return path


def _turns(y: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Per sample: whether the signal turns there (its first difference changes sign, flat steps skipped)."""
    d = np.diff(y)
    out = np.zeros(y.size, dtype=bool)
    moving = np.flatnonzero(d != 0.0)
    if moving.size >= 2:
        sign = np.sign(d[moving])
        flips = moving[1:][sign[1:] != sign[:-1]]
        out[flips] = True
    return out


def dither_mask(y: ArrayLike, window: int) -> NDArray[np.bool_]:
    """Per sample: whether ``y`` dithers around it (over a centred window, more than
    DITHER_EXTREMA_FRACTION of the samples are turns)."""
    arr = np.asarray(y, dtype=float)
    if arr.size < 3:
        return np.zeros(arr.size, dtype=bool)
    rate, _, _ = envelope(_turns(arr).astype(float), window)
    return rate > DITHER_EXTREMA_FRACTION


def envelope(y: ArrayLike, window: int) -> tuple[NDArray[np.float64], ...]:
    """(mean, min, max) of ``y`` over a centred window of ``window`` samples (edges padded with
    themselves)."""
    arr = np.asarray(y, dtype=float)
    w = max(1, min(int(window), arr.size))
    half = w // 2
    padded = np.pad(arr, (half, w - 1 - half), mode="edge")
    view = np.lib.stride_tricks.sliding_window_view(padded, w)
    return view.mean(axis=1), view.min(axis=1), view.max(axis=1)


def draw_signal(
    ax: plt.Axes,
    t: NDArray[np.float64],
    y: NDArray[np.float64],
    *,
    color: str,
    label: str,
    ls: str = "-",
    lw: float = 1.0,
) -> None:
    """``y`` against ``t``: a plain line where it is smooth and, where it dithers, its windowed mean inside
    its min-max envelope (the figures' captions say so: bench.report.style.FIGURE_NOTE)."""
    window = round(DITHER_WINDOW_S / TICK_PERIOD_S)
    y = np.asarray(y, dtype=float)
    mask = dither_mask(y, window)
    if not np.any(mask):
        ax.plot(t, y, color=color, ls=ls, lw=lw, label=label)
        return
    mean, lo, hi = envelope(y, window)
    # one line: the samples where it is smooth, the windowed mean where it dithers
    ax.plot(t, np.where(mask, mean, y), color=color, ls=ls, lw=lw, label=label)
    ax.fill_between(t, lo, hi, where=mask, color=color, alpha=0.18, lw=0)


def _mark_paper_settling(
    ax: plt.Axes, t_step: float, paper: Mapping[str, Mapping[str, float]] | None, columns: Sequence[str]
) -> None:
    """The paper's settling times as vertical lines after the step, one per paper column we drew."""
    if paper is None:
        return
    for column in ("simulation", "experiment"):
        if column in columns and "settling_s" in paper.get(column, {}):
            ts = paper[column]["settling_s"]
            ax.axvline(
                t_step + ts, color=COLORS[column], ls=":", lw=1.2, label=f"paper T_S, {column}: {ts:g} s"
            )


def response_overlay(
    runs: Sequence[RunData],
    experiment: str,
    quantity: str,
    title: str,
    path: Path,
    paper: Mapping[str, Mapping[str, float]] | None = None,
) -> Path | None:
    """Every column of one experiment on one pair of axes: response and setpoint above, PWM below; the
    paper's settling times marked after the (first) step when ``paper`` (Table 1 or 2) is given."""
    chosen = [r for c in COLORS if (r := _first(runs, experiment, c)) is not None]
    if not chosen:
        return None
    ylabel, attr = UNITS[quantity]
    fig, (ax, axu) = _subplots(2, 1, (9, 6.5), sharex=True, height_ratios=(2, 1))
    for r in chosen:
        c, ls = COLORS[r.column], STYLES[r.column]
        draw_signal(ax, r.time_s, getattr(r, attr), color=c, ls=ls, label=_label(r))
        draw_signal(axu, r.time_s, r.pwm, color=c, ls=ls, lw=0.8, label=_label(r))
    ax.step(chosen[0].time_s, chosen[0].setpoint, where="post", color="k", ls="--", lw=0.8, label="setpoint")
    changes = np.flatnonzero(np.diff(chosen[0].setpoint)) + 1
    if changes.size:
        _mark_paper_settling(ax, float(chosen[0].time_s[changes[0]]), paper, [r.column for r in chosen])
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="best", fontsize="small")
    ax.grid(alpha=0.3)
    axu.set_ylabel("control signal (PWM)")
    axu.set_xlabel("time (s)")
    axu.set_ylim(*PWM_AXIS)
    axu.grid(alpha=0.3)
    return _save(fig, path)


def response_columns(
    runs: Sequence[RunData], experiment: str, quantity: str, title: str, path: Path
) -> Path | None:
    """One panel pair per column (response with setpoint, control signal), side by side on shared scales."""
    chosen = [r for c in COLORS if (r := _first(runs, experiment, c)) is not None]
    if not chosen:
        return None
    ylabel, attr = UNITS[quantity]
    fig, axes = _subplots(2, len(chosen), (6 * len(chosen), 6), sharex=True, sharey="row", squeeze=False)
    for j, r in enumerate(chosen):
        ax, axu = axes[0][j], axes[1][j]
        draw_signal(ax, r.time_s, getattr(r, attr), color=COLORS[r.column], label=quantity)
        ax.step(r.time_s, r.setpoint, where="post", color="k", ls="--", lw=0.8, label="setpoint")
        ax.set_title(f"{title}: {_label(r)}")
        ax.set_ylabel(ylabel)
        ax.legend(loc="best", fontsize="small")
        ax.grid(alpha=0.3)
        draw_signal(axu, r.time_s, r.pwm, color=COLORS[r.column], lw=0.8, label="PWM")
        axu.set_ylabel("control signal (PWM)")
        axu.set_xlabel("time (s)")
        axu.set_ylim(*PWM_AXIS)
        axu.grid(alpha=0.3)
    return _save(fig, path)


def _direction(r: RunData) -> int:
    return 1 if r.setpoint.size and r.setpoint[-1] >= r.setpoint[0] else -1


def normalized_steps(
    runs: Sequence[RunData],
    experiment: str,
    quantity: str,
    title: str,
    path: Path,
    paper: Mapping[str, Mapping[str, float]] | None = None,
    directions: Mapping[int, str] | None = None,
) -> Path | None:
    """One panel per direction: every run's response, every column on the same axis (line style per
    column, colour per step), as (y - y0) / (r - y0) against the time since its step, with the 2 % band
    and the paper's settling times."""
    chosen = [r for r in runs if r.experiment == experiment and r.completed and r.time_s.size]
    if not chosen:
        return None
    _, attr = UNITS[quantity]
    names = directions or {1: "up", -1: "down"}
    fig, axes = _subplots(1, 2, (13, 4.8), sharey=True, squeeze=False)
    variants = list(dict.fromkeys(r.variant or r.key for r in chosen))
    cmap = plt.get_cmap("viridis", max(len(variants), 2))
    for j, d in enumerate((1, -1)):
        ax = axes[0][j]
        for r in chosen:
            if _direction(r) != d:
                continue
            try:
                m = step_of_run(r, quantity)
            except MetricError:
                continue
            after = r.time_s >= m.t_step_s
            fraction = (getattr(r, attr)[after] - m.initial) / (m.reference - m.initial)
            color = cmap(variants.index(r.variant or r.key))
            label = f"{r.variant or r.key}, {r.column}"
            draw_signal(
                ax,
                r.time_s[after] - m.t_step_s,
                fraction,
                color=color,
                ls=STYLES.get(r.column, "-"),
                label=label,
            )
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.axhspan(1.0 - SETTLING_BAND, 1.0 + SETTLING_BAND, color="k", alpha=0.08)
        _mark_paper_settling(ax, 0.0, paper, list(COLORS))
        ax.set(
            title=f"{title}: {names.get(d, d)}",
            xlabel="time since the step (s)",
            ylabel="fraction of the step",
        )
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize="x-small", ncol=2)
    return _save(fig, path)


def _sweep(runs: Sequence[RunData], experiment: str, column: str) -> list[RunData]:
    chosen = [
        r for r in runs if r.experiment == experiment and r.column == column and r.completed and r.repeat == 1
    ]
    return sorted(chosen, key=lambda r: -float(r.params.get("ks_n_per_mm", 0.0)))


def compliance_figures(runs: Sequence[RunData], experiment: str, out: Path) -> list[tuple[Path, str]]:
    """Figure 16 (force against time, and against the position error, per ks) and Figure 17 (position and
    PWM, per ks): one panel per ks, every column overlaid on it at one scale, with the paper's ks line
    F = ks e (eq 24), the target and the time each column gets 90 % of the way."""
    columns = [c for c in COLORS if _sweep(runs, experiment, c)]
    if not columns:
        return []
    by_ks: dict[float, dict[str, RunData]] = {}
    for column in columns:
        for r in _sweep(runs, experiment, column):
            by_ks.setdefault(float(r.params["ks_n_per_mm"]), {})[column] = r
    ks_list = sorted(by_ks, reverse=True)
    n = len(ks_list)
    fig16, ax16 = _subplots(2, n, (5.5 * n, 7.5), squeeze=False, sharey="row")
    fig17, ax17 = _subplots(
        2, n, (5.5 * n, 6.5), sharex=True, sharey="row", squeeze=False, height_ratios=(2, 1)
    )
    for j, ks in enumerate(ks_list):
        for column, r in by_ks[ks].items():
            c, ls = COLORS[column], STYLES[column]
            target = float(r.params["target_mm"])
            draw_signal(ax16[0][j], r.time_s, r.force_n, color=c, ls=ls, label=_label(r))
            on = r.event_time(TARGET_STEP_EVENT) or 0.0
            active = r.time_s >= on
            err = target - r.position_mm[active]
            ax16[1][j].plot(err, r.force_n[active], lw=0.7, color=c, ls=ls, label=_label(r))
            ax17[0][j].plot(r.time_s, r.position_mm, lw=1.1, color=c, ls=ls, label=_label(r))
            reach = approach_time_s(r)
            if np.isfinite(reach):
                start = float(r.params["start_mm"])
                ax17[0][j].plot(
                    [on + reach], [start + APPROACH_FRACTION * (target - start)], "o", color=c, mfc="none"
                )
            draw_signal(ax17[1][j], r.time_s, r.pwm, color=c, ls=ls, lw=0.7, label=_label(r))
        any_run = next(iter(by_ks[ks].values()))
        target = float(any_run.params["target_mm"])
        lo, hi = ax16[1][j].get_xlim()
        span = np.array([lo, hi])
        ax16[1][j].plot(
            span, ks * span, color="k", ls="-.", lw=1, label=f"paper: F = ks e, ks {ks:g} N/mm (eq 24)"
        )
        ax16[1][j].set_xlim(lo, hi)
        ax17[0][j].axhline(target, color="k", ls="--", lw=0.8, label=f"paper: target {target:g} mm")
        ax16[0][j].set(title=f"Stiffness, ks = {ks:g} N/mm: force", xlabel="time (s)", ylabel="force (N)")
        ax16[1][j].set(
            title=f"ks = {ks:g} N/mm: force against position error",
            xlabel="position error e (mm)",
            ylabel="force (N)",
        )
        ax17[0][j].set(
            title=f"ks = {ks:g} N/mm (circles: {APPROACH_FRACTION:.0%} of the way)", ylabel="position (mm)"
        )
        ax17[1][j].set(xlabel="time (s)", ylabel="control signal (PWM)", ylim=PWM_AXIS)
        for ax in (ax16[0][j], ax16[1][j], ax17[0][j], ax17[1][j]):
            ax.grid(alpha=0.3)
        for ax in (ax16[0][j], ax16[1][j], ax17[0][j]):
            ax.legend(loc="best", fontsize="x-small")
    p16 = _save(fig16, out / "fig16_stiffness.png")
    p17 = _save(fig17, out / "fig17_compliance_position.png")
    return [
        (p16, "Figure 16: stiffness characteristic responses (compliance without mass), per ks, every column "
         "on one axis; below, the force against the position error beside the paper's F = ks e"),
        (p17, "Figure 17: position step responses for different stiffness, every column on one axis (target "
         "dashed; circles where each gets 90 % of the way)"),
    ]  # fmt: skip


def deflection_figure(
    runs: Sequence[RunData], experiment: str, rows: Sequence[DeflectionRow], out: Path
) -> tuple[Path, str] | None:
    """Figure 18: the deflection under the mass per ks against the time since it was hung on, with m g / ks
    and the paper's measured value per ks, and the peak deflection against ks beside m g / ks."""
    chosen = next((c for c in ("experiment", "simulation") if _sweep(runs, experiment, c)), None)
    if chosen is None:
        return None
    paper = paper_data.TABLE3_DEFLECTION
    paper_ni = {p["ks_n_per_mm"]: p["ni_mm"] for p in paper}
    fig, (ax, axd) = _subplots(1, 2, (13, 5))
    first = _sweep(runs, experiment, chosen)[0]
    mass = float(first.params["mass_kg"])
    for r in _sweep(runs, experiment, chosen):
        on = r.event_time("mass on")
        if on is None:
            continue
        ks = float(r.params["ks_n_per_mm"])
        before = (r.time_s < on) & (r.time_s >= on - 0.5)
        baseline = float(np.mean(r.position_mm[before])) if np.any(before) else float(r.position_mm[0])
        (line,) = ax.plot(r.time_s - on, r.position_mm - baseline, lw=1, label=f"ks = {ks:g} N/mm")
        ax.axhline(mass * TABLE3_GRAVITY_M_S2 / ks, color=line.get_color(), ls=":", lw=1)
        if ks in paper_ni:
            ax.plot([0.0], [paper_ni[ks]], "s", mfc="none", color=line.get_color())
    off = first.event_time("mass off")
    on0 = first.event_time("mass on")
    if off is not None and on0 is not None:
        ax.axvline(off - on0, color="k", ls=":", lw=1)
        ax.annotate("mass off", (off - on0, ax.get_ylim()[1]), ha="left", va="top")
    ax.set(
        title=f"Deflection under {mass:g} kg, {chosen} (dotted: m g / ks; squares: paper NI)",
        xlabel="time since the mass was hung on (s)",
        ylabel="deflection (mm)",
    )
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    all_ks = [r.ks_n_per_mm for r in rows] + [p["ks_n_per_mm"] for p in paper]
    ks_line = np.linspace(min(all_ks) * 0.8, max(all_ks) * 1.1, THEORY_LINE_POINTS)
    axd.plot(ks_line, mass * TABLE3_GRAVITY_M_S2 / ks_line, color="k", label="theory m g / ks (eq 27)")
    axd.plot(
        [p["ks_n_per_mm"] for p in paper], [p["ni_mm"] for p in paper], "s", mfc="none", label="paper: NI"
    )
    axd.plot(
        [p["ks_n_per_mm"] for p in paper],
        [p["embedded_mm"] for p in paper],
        "^",
        mfc="none",
        label="paper: PSoC",
    )
    if rows:
        axd.plot(
            [r.ks_n_per_mm for r in rows],
            [r.peak_mm for r in rows],
            "o",
            color="tab:red",
            label="ours: peak, read from the samples",
        )
    axd.set(title="Table 3: deflection against stiffness", xlabel="ks (N/mm)", ylabel="deflection (mm)")
    axd.legend(loc="best")
    axd.grid(alpha=0.3)
    return _save(fig, out / "fig18_deflection.png"), "Figure 18: deflection under the mass, and Table 3"


def excitation_figure(
    runs: Sequence[RunData], experiment: str, quantity: str, path: Path, caption: str
) -> tuple[Path, str] | None:
    """An identification record: the response (above) to the PWM of the board's generator (below), every
    column on the same axes."""
    chosen = [r for c in COLORS if (r := _first(runs, experiment, c)) is not None]
    if not chosen:
        return None
    ylabel, attr = UNITS[quantity]
    fig, (ax, axu) = _subplots(2, 1, (9, 6), sharex=True)
    for r in chosen:
        c, ls = COLORS[r.column], STYLES[r.column]
        ax.plot(r.time_s, getattr(r, attr), color=c, ls=ls, lw=0.8, label=_label(r))
        axu.plot(r.time_s, r.pwm, color=c, ls=ls, lw=0.6, label=_label(r))
    ax.set(title=experiment, ylabel=ylabel)
    axu.set(xlabel="time (s)", ylabel="PWM")
    ax.legend(loc="best", fontsize="small")
    ax.grid(alpha=0.3)
    axu.grid(alpha=0.3)
    return _save(fig, path), caption
