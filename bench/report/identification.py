"""The selection report of an identification: criteria table, chosen model, poles and zeros with a
stability verdict beside the paper's model, a pole-zero plot (the paper's Figure 2) and the measured
validation output against the model's simulated output (eq 5, like MATLAB ``compare``).

The report side of ``pneumo-bench identify``: it draws and writes what the numerics
(:mod:`bench.identify`) computed."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bench.identify.arx import ArxModel, poles, velocity_gain
from bench.identify.estimate import one_step_segments, simulate_segments
from bench.identify.paper import PAPER_EQUATION, paper_model
from bench.identify.pipeline import Identification
from bench.identify.selection import shift_input
from bench.report.figures import FIGURE_DPI

IDENT_FIT_TARGET_PCT: float = 90.0
"""The paper's validation fit (Section 2: "more than 90 %"), shown against each model in the report."""

POLE_ZERO_PNG = "pole_zero.png"
COMPARE_PNG = "validation_compare.png"
REPORT_MD = "report.md"


def model_zeros(model: ArxModel) -> np.ndarray:
    """Zeros of B (roots of b1 z^(nb-1) + ... + b_nb), excluding the delay's zeros at the origin."""
    return np.roots(model.b) if model.nb > 1 else np.array([])


def _fmt_complex(z: complex) -> str:
    return f"{z.real:.4f}" if abs(z.imag) < 1e-12 else f"{z.real:.4f}{z.imag:+.4f}j"


def plot_pole_zero(
    path: Path, model: ArxModel, title: str, reference: ArxModel | None, ref_label: str
) -> Path:
    """Figure 2: poles (x) and zeros (o) in the z-plane with the unit circle; the reference model in grey."""
    fig, ax = plt.subplots(figsize=(5.2, 5.2))
    theta = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(theta), np.sin(theta), color="0.6", lw=0.8)
    if reference is not None:
        rp, rz = poles(reference), model_zeros(reference)
        ax.plot(rp.real, rp.imag, "x", color="0.55", ms=9, mew=1.5, label=f"{ref_label} poles")
        ax.plot(rz.real, rz.imag, "o", mfc="none", color="0.55", ms=9, label=f"{ref_label} zeros")
    p, z = poles(model), model_zeros(model)
    ax.plot(p.real, p.imag, "x", color="C3", ms=10, mew=2, label="identified poles")
    ax.plot(z.real, z.imag, "o", mfc="none", color="C0", ms=10, mew=1.5, label="identified zeros")
    ax.axhline(0, color="0.85", lw=0.6)
    ax.axvline(0, color="0.85", lw=0.6)
    ax.set_aspect("equal")
    lim = max(1.1, float(np.max(np.abs(np.concatenate([p, z, [1.0]])))) * 1.1)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(title)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


def plot_compare(path: Path, ident: Identification) -> Path:
    """Measured validation output against the model's simulation (and its one-step prediction)."""
    model = ident.chosen.model
    shifted = shift_input(ident.validation, ident.chosen.u_offset)
    simulated = np.concatenate(simulate_segments(model, shifted)) + ident.y_offset
    one_step = np.concatenate(one_step_segments(model, shifted)) + ident.y_offset
    measured = np.concatenate([seg.y for seg in ident.validation.segments]) + ident.y_offset
    u = np.concatenate([seg.u for seg in ident.validation.segments]) + ident.u_offset
    t = np.arange(measured.size) * ident.data.ts_s
    unit = f" ({ident.data.output_unit})" if ident.data.output_unit else ""
    fig, (ax_y, ax_u) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, height_ratios=(3, 1))
    ax_y.plot(t, measured, color="k", lw=1.0, label="measured (validation data)")
    ax_y.plot(
        t,
        simulated,
        color="C3",
        lw=1.0,
        label=f"model {ident.chosen.structure}, simulation: fit {ident.chosen.fit_pct:.1f} %",
    )
    ax_y.plot(
        t,
        one_step,
        color="C0",
        lw=0.6,
        ls=":",
        label=f"one-step prediction: fit {ident.chosen.one_step_fit_pct:.2f} %",
    )
    ax_y.set_ylabel(f"{ident.data.output_name}{unit}")
    ax_y.legend(fontsize=8)
    ax_u.step(t, u, where="post", color="0.3", lw=0.8)
    ax_u.set_ylabel(f"{ident.data.input_name}")
    ax_u.set_xlabel("time in validation data (s; segments joined)")
    fig.tight_layout()
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


def _split_line(ident: Identification) -> str:
    """Where the estimation and validation data came from."""
    if ident.validation_data is not None:
        return (
            f"- estimation: the whole estimation run ({ident.estimation.n_samples} samples); validation: a "
            f"separate excitation ({ident.validation.n_samples} samples in "
            f"{len(ident.validation.segments)} segment(s), {', '.join(ident.validation_data.sources)})"
        )
    return (
        f"- estimation: first {ident.estimation_fraction:.0%} ({ident.estimation.n_samples} samples), "
        f"validation: the rest ({ident.validation.n_samples} samples)"
    )


def _criteria_table(ident: Identification) -> list[str]:
    lines = [
        "| structure | V (est.) | FPE (eq 2) | AIC paper (eq 4) | AIC MATLAB | fit % (eq 5, simulation) "
        "| one-step fit % (not eq 5) | stable |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in ident.results:
        mark = " **(chosen)**" if r is ident.chosen else ""
        lines.append(
            f"| {r.structure}{mark} | {r.loss_v:.6g} | {r.fpe:.6g} | {r.aic_paper:.4f} "
            f"| {r.aic_normalized:.4f} "
            f"| {r.fit_pct:.2f} | {r.one_step_fit_pct:.3f} | {'yes' if r.stable else 'NO'} |"
        )
    return lines


def _gain_lines(model: ArxModel, kind: str | None) -> list[str]:
    p = poles(model)
    if kind == "position" and np.min(np.abs(p - 1.0)) < 0.05:
        return [f"- velocity gain B(1)/A'(1): {velocity_gain(model):.6g} per sample per PWM count"]
    den = float(np.sum(np.concatenate(([1.0], model.a))))
    if den != 0.0:
        return [f"- DC gain B(1)/A(1): {float(np.sum(model.b)) / den:.6g} per PWM count"]
    return []


def write_report(
    out_dir: str | Path,
    ident: Identification,
    *,
    kind: str | None = None,
    title: str = "Identification",
    excitation: Sequence[str] = (),
) -> Path:
    """Write report.md, pole_zero.png and validation_compare.png into ``out_dir``; returns report.md's path.

    ``kind`` ("position" or "force") puts the paper's model (eq 6 or 7) beside the identified one;
    ``excitation`` lines (e.g. the pilot run's retract ratio) follow the data lines.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = ident.chosen.model
    reference = paper_model(kind) if kind in PAPER_EQUATION else None
    ref_label = PAPER_EQUATION.get(kind or "", "")
    plot_pole_zero(
        out / POLE_ZERO_PNG, model, f"Pole-zero map, ARX {ident.chosen.structure}", reference, ref_label
    )
    plot_compare(out / COMPARE_PNG, ident)
    lines = [
        f"# {title}",
        "",
        *_data_lines(ident, excitation),
        "",
        "## Criteria per structure",
        "",
        "V, FPE and AIC on the estimation data (d = na + nb); fit % on the validation data by simulation "
        "(eq 5, like MATLAB `compare`). The one-step fit is shown for comparison only: it is not the "
        "paper's fit.",
        "",
        *_criteria_table(ident),
        "",
        *_chosen_model_lines(ident, kind, reference, ref_label),
        "",
        f"![pole-zero map (Figure 2)]({POLE_ZERO_PNG})",
        "",
        f"![validation: measured vs model]({COMPARE_PNG})",
        "",
    ]
    path = out / REPORT_MD
    path.write_text("\n".join(lines))
    return path


def _data_lines(ident: Identification, excitation: Sequence[str]) -> list[str]:
    """What was fitted: the data, its sources, the ``excitation`` lines, the operating point removed, the
    estimation/validation split and how the structure was chosen."""
    return [
        f"- data: {ident.data.n_samples} samples in {len(ident.data.segments)} segment(s), "
        f"Ts = {ident.data.ts_s} s, "
        f"input `{ident.data.input_name}`, output `{ident.data.output_name}`",
        f"- sources: {', '.join(ident.data.sources) or '(in memory)'}",
        *excitation,
        f"- operating point (`{ident.detrend}`): the model maps u - u0 to y - y0 with "
        f"u0 = {ident.model_u_offset:.6g} PWM, y0 = {ident.y_offset:.6g}",
        _split_line(ident),
        f"- selected by: {ident.criterion.value} among the stable structures "
        f"({sum(1 for r in ident.results if r.stable)} of {len(ident.results)}; an unstable one is not "
        f"chosen) -> **{ident.chosen.structure}**",
    ]


def _chosen_model_lines(
    ident: Identification, kind: str | None, reference: ArxModel | None, ref_label: str
) -> list[str]:
    """The chosen model's section: its polynomials, validation fit against the paper's target, gain,
    stability verdict, and its poles and zeros beside the paper's ``reference`` model when there is one."""
    model = ident.chosen.model
    p = poles(model)
    z = model_zeros(model)
    verdict = (
        "stable (all poles inside the unit circle)"
        if ident.chosen.stable
        else (
            f"NOT stable: pole(s) on or outside the unit circle: "
            f"{', '.join(_fmt_complex(v) for v in p if abs(v) >= 1.0)}"
        )
    )
    fit_ok = "meets" if ident.chosen.fit_pct >= IDENT_FIT_TARGET_PCT else "does NOT meet"
    lines = [
        "## Chosen model",
        "",
        f"- A(z^-1) = 1 + {' + '.join(f'({v:.7g}) z^-{i + 1}' for i, v in enumerate(model.a))}",
        f"- B(z^-1) = {' + '.join(f'({v:.7g}) z^-{i + model.nk}' for i, v in enumerate(model.b))}",
        f"- validation fit {ident.chosen.fit_pct:.2f} % ({fit_ok} the paper's {IDENT_FIT_TARGET_PCT:g} %)",
        *_gain_lines(model, kind),
        f"- verdict: {verdict}",
        "",
        "| | poles | zeros |",
        "|---|---|---|",
        f"| identified | {', '.join(_fmt_complex(v) for v in p)} "
        f"| {', '.join(_fmt_complex(v) for v in z) or '-'} |",
    ]
    if reference is not None:
        lines.append(
            f"| paper {ref_label} | {', '.join(_fmt_complex(v) for v in poles(reference))} "
            f"| {', '.join(_fmt_complex(v) for v in model_zeros(reference))} |"
        )
        lines += ["", *[f"{line} (paper {ref_label})" for line in _gain_lines(reference, kind)]]
    return lines
