"""PNG figures of a sweep (matplotlib, Agg backend): a metric against each varied parameter, and the Pareto
front of a design trade-off. Axes are labelled and scaled in their engineering units (bench.sweep.units);
legends sit outside the axes, so no point is hidden under one."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike

from bench.sweep.units import label, scaled

FIGURE_DPI: int = 100
PANELS_PER_ROW: int = 3
PANEL_SIZE_IN: tuple[float, float] = (4.0, 3.2)
JITTER: float = 0.15
"""Half-width of the horizontal spread of points at one value of a categorical parameter."""
NOT_FINITE_NOTE = "no value (never settled, or no run): at the top"


@dataclass(frozen=True, slots=True)
class Axis:
    """One varied parameter: its name, its value per task, and the base campaign's value."""

    name: str
    values: Sequence[Any]
    nominal: Any


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


def _positions(axis: Axis) -> tuple[np.ndarray, list[str] | None, float | None]:
    """x positions of the tasks, tick labels for a categorical parameter, x of the nominal value."""
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in axis.values)
    if numeric:
        nominal = scaled(axis.name, float(axis.nominal)) if isinstance(axis.nominal, int | float) else None
        return np.asarray([scaled(axis.name, v) for v in axis.values], dtype=float), None, nominal
    levels = sorted({str(v) for v in axis.values})
    index = {v: i for i, v in enumerate(levels)}
    rng = np.random.default_rng(0)  # the jitter only separates points; fixed so figures do not change
    x = np.asarray([index[str(v)] for v in axis.values], dtype=float) + rng.uniform(
        -JITTER, JITTER, len(axis.values)
    )
    nominal = float(index[str(axis.nominal)]) if str(axis.nominal) in index else None
    return x, levels, nominal


def metric_scatter(
    metric: str,
    y: ArrayLike,
    axes: Sequence[Axis],
    passed: ArrayLike,
    path: Path,
    *,
    nominal_y: float | None = None,
    limits: tuple[float | None, float | None] = (None, None),
) -> Path:
    """``metric`` of each task against each varied parameter: passed tasks blue, the others red, the base
    campaign's value as a cross, the criterion's bounds as dashed lines; a non-finite value sits on the top
    edge."""
    values = np.asarray([scaled(metric, v) for v in np.asarray(y, dtype=float)], dtype=float)
    ok = np.asarray(passed, dtype=bool)
    finite = np.isfinite(values)
    top = float(np.max(values[finite])) if finite.any() else 1.0
    shown = np.where(finite, values, top)
    cols = min(PANELS_PER_ROW, len(axes))
    rows = -(-len(axes) // cols)
    fig, grid = plt.subplots(
        rows,
        cols,
        figsize=(PANEL_SIZE_IN[0] * cols, PANEL_SIZE_IN[1] * rows),
        squeeze=False,
        layout="constrained",
    )
    for k, axis in enumerate(axes):
        ax = grid[k // cols][k % cols]
        x, labels, x_nominal = _positions(axis)
        ax.scatter(x[ok], shown[ok], s=14, color="tab:blue", label="passed")
        ax.scatter(x[~ok & finite], shown[~ok & finite], s=14, color="tab:red", label="not passed")
        if np.any(~finite):
            ax.scatter(x[~finite], shown[~finite], s=18, marker="^", color="tab:red", label=NOT_FINITE_NOTE)
        if x_nominal is not None and nominal_y is not None and np.isfinite(nominal_y):
            ax.scatter(
                [x_nominal], [scaled(metric, nominal_y)], s=70, marker="x", color="black", label="nominal"
            )
        for bound in limits:
            if bound is not None:
                ax.axhline(
                    scaled(metric, bound), color="gray", linestyle="--", linewidth=1, label="criterion"
                )
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(label(axis.name))
        ax.set_ylabel(label(metric))
        ax.grid(True, alpha=0.3)
    for k in range(len(axes), rows * cols):
        grid[k // cols][k % cols].set_visible(False)
    handles, names = grid[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncols=len(names), fontsize="small")
    fig.suptitle(f"{label(metric)} against the varied parameters")
    return _save(fig, path)


def pareto_figure(names: Sequence[str], objectives: ArrayLike, front: Sequence[int], path: Path) -> Path:
    """The first two objectives of every task, the non-dominated tasks joined; with a third objective it
    colours the points."""
    raw = np.asarray(objectives, dtype=float)
    y = np.column_stack([[scaled(n, v) for v in raw[:, j]] for j, n in enumerate(names)]) if raw.size else raw
    keep = np.all(np.isfinite(y), axis=1)
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    if y.shape[1] >= 3:
        points = ax.scatter(y[keep, 0], y[keep, 1], c=y[keep, 2], s=18, cmap="viridis")
        fig.colorbar(points, ax=ax, label=label(names[2]))
    else:
        ax.scatter(y[keep, 0], y[keep, 1], s=18, color="tab:blue")
    f = np.asarray(front, dtype=int)
    if f.size:
        ax.scatter(y[f, 0], y[f, 1], s=80, facecolors="none", edgecolors="tab:red", label="Pareto front")
        fig.legend(loc="outside lower center", fontsize="small")
    ax.set_xlabel(label(names[0]))
    ax.set_ylabel(label(names[1]))
    ax.grid(True, alpha=0.3)
    ax.set_title("Design trade-off (all objectives minimised)")
    return _save(fig, path)
