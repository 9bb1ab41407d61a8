"""PNG figures like the paper's 12-18: responses with their setpoint and control signal, and Table 3's
deflection against ks with the theory line m g / ks (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from bench.report import paper_data
from bench.report.analysis import DeflectionRow, step_of_run
from bench.report.metrics import MetricError
from bench.report.paper_data import TABLE3_GRAVITY_M_S2
from bench.report.runs import RunData
from protocol.constants import PWM_MAX

FIGURE_DPI: int = 100
"""Resolution of the report's PNG figures."""

PWM_AXIS_MARGIN: float = 1.06
"""Control-signal axes span +-PWM_MAX times this, so a saturated signal stays visible."""

THEORY_LINE_POINTS: int = 200
"""Points of the m g / ks curve in Figure 18."""

PWM_AXIS = (-PWM_MAX * PWM_AXIS_MARGIN, PWM_MAX * PWM_AXIS_MARGIN)
"""Control-signal axes always span the whole PWM range, so figures compare at a glance."""

LAYOUT = "constrained"
"""matplotlib's constrained layout: one solve per figure, far cheaper than tight_layout's repeated fits."""

COLORS = {"simulation": "tab:blue", "experiment": "tab:red", "paper_law": "tab:gray"}
UNITS = {"position": ("position (mm)", "position_mm"), "force": ("force (N)", "force_n")}


def _first(runs: Sequence[RunData], experiment: str, column: str) -> RunData | None:
    for r in runs:
        if r.experiment == experiment and r.column == column and r.completed and r.time_s.size:
            return r
    return None


def _label(r: RunData) -> str:
    return f"{r.column} ({r.plant})" if r.plant else r.column


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


def response_overlay(
    runs: Sequence[RunData], experiment: str, quantity: str, title: str, path: Path
) -> Path | None:
    """Both columns of one experiment on one pair of axes: response and setpoint above, PWM below."""
    chosen = [r for c in COLORS if (r := _first(runs, experiment, c)) is not None]
    if not chosen:
        return None
    ylabel, attr = UNITS[quantity]
    fig, (ax, axu) = plt.subplots(2, 1, sharex=True, figsize=(8, 6), height_ratios=(2, 1), layout=LAYOUT)
    for r in chosen:
        ax.plot(r.time_s, getattr(r, attr), color=COLORS[r.column], label=_label(r))
        axu.plot(r.time_s, r.pwm, color=COLORS[r.column], lw=0.8, label=_label(r))
    ax.step(chosen[0].time_s, chosen[0].setpoint, where="post", color="k", ls="--", lw=1, label="setpoint")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    axu.set_ylabel("control signal (PWM)")
    axu.set_xlabel("time (s)")
    axu.set_ylim(*PWM_AXIS)
    axu.grid(alpha=0.3)
    return _save(fig, path)


def response_columns(
    runs: Sequence[RunData], experiment: str, quantity: str, title: str, path: Path
) -> Path | None:
    """One panel pair per column (response with setpoint, control signal), side by side."""
    chosen = [r for c in COLORS if (r := _first(runs, experiment, c)) is not None]
    if not chosen:
        return None
    ylabel, attr = UNITS[quantity]
    fig, axes = plt.subplots(
        2, len(chosen), sharex=True, squeeze=False, figsize=(6 * len(chosen), 6), layout=LAYOUT
    )
    for j, r in enumerate(chosen):
        ax, axu = axes[0][j], axes[1][j]
        ax.plot(r.time_s, getattr(r, attr), color=COLORS[r.column], label=quantity)
        ax.step(r.time_s, r.setpoint, where="post", color="k", ls="--", lw=1, label="setpoint")
        ax.set_title(f"{title}: {_label(r)}")
        ax.set_ylabel(ylabel)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
        axu.plot(r.time_s, r.pwm, color=COLORS[r.column], lw=0.8)
        axu.set_ylabel("control signal (PWM)")
        axu.set_xlabel("time (s)")
        axu.set_ylim(*PWM_AXIS)
        axu.grid(alpha=0.3)
    return _save(fig, path)


def normalized_steps(
    runs: Sequence[RunData], experiment: str, quantity: str, title: str, path: Path
) -> Path | None:
    """One panel per column: every run's response as (y - y0) / (r - y0) against the time since its step,
    with the 2 % settling band; the legend names each run's swept value."""
    columns = [c for c in COLORS if _first(runs, experiment, c) is not None]
    if not columns:
        return None
    _, attr = UNITS[quantity]
    fig, axes = plt.subplots(
        1, len(columns), sharey=True, squeeze=False, figsize=(6 * len(columns), 4.5), layout=LAYOUT
    )
    for j, column in enumerate(columns):
        ax = axes[0][j]
        for r in runs:
            if r.experiment != experiment or r.column != column or not r.completed or not r.time_s.size:
                continue
            try:
                m = step_of_run(r)
            except MetricError:
                continue
            after = r.time_s >= m.t_step_s
            fraction = (getattr(r, attr)[after] - m.initial) / (m.reference - m.initial)
            ax.plot(r.time_s[after] - m.t_step_s, fraction, lw=1, label=r.variant or r.key)
        ax.axhline(1.0, color="k", ls="--", lw=1)
        ax.axhspan(0.98, 1.02, color="k", alpha=0.08)
        ax.set(title=f"{title}: {column}", xlabel="time since the step (s)", ylabel="fraction of the step")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def _sweep(runs: Sequence[RunData], experiment: str, column: str) -> list[RunData]:
    chosen = [
        r for r in runs if r.experiment == experiment and r.column == column and r.completed and r.repeat == 1
    ]
    return sorted(chosen, key=lambda r: -float(r.params.get("ks_n_per_mm", 0.0)))


def compliance_figures(runs: Sequence[RunData], experiment: str, out: Path) -> list[tuple[Path, str]]:
    """Figure 16 (force against time, and against the position error, per ks) and Figure 17 (position)."""
    columns = [c for c in COLORS if _sweep(runs, experiment, c)]
    if not columns:
        return []
    fig16, ax16 = plt.subplots(2, len(columns), squeeze=False, figsize=(6 * len(columns), 7), layout=LAYOUT)
    fig17, ax17 = plt.subplots(
        2, len(columns), sharex=True, squeeze=False, figsize=(6 * len(columns), 6), layout=LAYOUT
    )
    for j, column in enumerate(columns):
        for r in _sweep(runs, experiment, column):
            ks = float(r.params["ks_n_per_mm"])
            target = float(r.params["target_mm"])
            label = f"ks = {ks:g} N/mm"
            (line,) = ax16[0][j].plot(r.time_s, r.force_n, lw=1, label=label)
            on = r.event_time("target step") or 0.0
            active = r.time_s >= on
            err = target - r.position_mm[active]
            ax16[1][j].plot(err, r.force_n[active], lw=0.8, color=line.get_color(), label=label)
            span = np.array([err.min(initial=0.0), err.max(initial=0.0)])
            ax16[1][j].plot(span, ks * span, ls=":", color=line.get_color())
            ax17[0][j].plot(r.time_s, r.position_mm, lw=1, color=line.get_color(), label=label)
            ax17[1][j].plot(r.time_s, r.pwm, lw=0.6, color=line.get_color())
        ax17[0][j].axhline(
            float(_sweep(runs, experiment, column)[0].params["target_mm"]), color="k", ls="--", lw=1
        )
        ax16[0][j].set(title=f"Stiffness: force, {column}", xlabel="time (s)", ylabel="force (N)")
        ax16[1][j].set(
            title="force against position error (dotted: ks e)",
            xlabel="position error e (mm)",
            ylabel="force (N)",
        )
        ax17[0][j].set(title=f"Position under compliance control, {column}", ylabel="position (mm)")
        ax17[1][j].set(xlabel="time (s)", ylabel="control signal (PWM)", ylim=PWM_AXIS)
        for ax in (ax16[0][j], ax16[1][j], ax17[0][j], ax17[1][j]):
            ax.grid(alpha=0.3)
        ax16[0][j].legend(loc="best")
        ax17[0][j].legend(loc="best")
    p16 = _save(fig16, out / "fig16_stiffness.png")
    p17 = _save(fig17, out / "fig17_compliance_position.png")
    return [
        (p16, "Figure 16: stiffness characteristic responses (compliance without mass), per ks"),
        (p17, "Figure 17: position step responses for different stiffness (target dashed)"),
    ]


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
    fig, (ax, axd) = plt.subplots(1, 2, figsize=(13, 5), layout=LAYOUT)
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
    """An identification record: the response (above) to the PWM of the board's generator (below), one
    column per result column."""
    columns = [c for c in COLORS if _first(runs, experiment, c) is not None]
    if not columns:
        return None
    ylabel, attr = UNITS[quantity]
    fig, axes = plt.subplots(2, len(columns), squeeze=False, figsize=(6 * len(columns), 6), layout=LAYOUT)
    for j, column in enumerate(columns):
        r = _first(runs, experiment, column)
        assert r is not None
        ax, axu = axes[0][j], axes[1][j]
        ax.plot(r.time_s, getattr(r, attr), color=COLORS[column], lw=0.8)
        ax.set(title=f"{experiment}: {_label(r)}", ylabel=ylabel)
        axu.plot(r.time_s, r.pwm, color="k", lw=0.6)
        axu.set(xlabel="time (s)", ylabel="PWM")
        ax.grid(alpha=0.3)
        axu.grid(alpha=0.3)
    return _save(fig, path), caption
