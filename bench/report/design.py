"""A design as JSON (design.json) and as a short markdown report with its linear step response figure.

The report side of ``pneumo-bench design``: plain values, markdown and a PNG from a design the numerics
(:mod:`bench.design`) made; the workflow (:mod:`bench.workflows.design`) writes the files.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import control
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bench.design.design import Design
from bench.design.horizon import HorizonSearch
from bench.design.laws import law_name
from bench.design.response import StepResponse
from bench.report.figures import FIGURE_DPI
from bench.report.metrics import RISE_LIMITS, SETTLING_BAND

DESIGN_JSON = "design.json"
DESIGN_MD = "design.md"
STEP_PNG = "design_step.png"


def _pair(z: complex) -> list[float]:
    return [float(z.real), float(z.imag)]


def linear_step_info(response: StepResponse) -> dict[str, float]:
    """Rise (10-90 %) and settling (2 %) time of the linear step response, reference as final value
    (NaN when the response never reaches 90 % of the step, e.g. held back by the PWM limit)."""
    if not np.any(np.sign(response.step) * (response.y - RISE_LIMITS[1] * response.step) >= 0.0):
        return {"rise_s": math.nan, "settling_s": math.nan, "overshoot_pct": 0.0}
    info = control.step_info(
        response.y,
        T=response.time_s,
        yfinal=response.step,
        SettlingTimeThreshold=SETTLING_BAND,
        RiseTimeLimits=RISE_LIMITS,
    )
    return {
        "rise_s": float(info["RiseTime"]),
        "settling_s": float(info["SettlingTime"]),
        "overshoot_pct": float(info["Overshoot"]),
    }


def design_dict(
    design: Design,
    *,
    bank: str,
    raw: dict[str, int] | None = None,
    search: HorizonSearch | None = None,
    responses: dict[str, StepResponse] | None = None,
    model_path: str | None = None,
) -> dict[str, Any]:
    """Everything about a design as plain JSON values."""
    body: dict[str, Any] = {
        "bank": bank,
        "model_file": model_path,
        "law": law_name(design.law),
        "ts": design.ts_s,
        "a": [float(-v) for v in design.model.a[0]],
        "c": [float(v) for v in design.model.c[0]],
        "psi": design.gains.psi,
        "n": design.gains.n,
        "s": design.gains.s,
        "kc": list(design.gains.kc),
        "pc": design.gains.pc,
        "observer_poles": [_pair(p) for p in design.observer_poles],
        "k_ob": list(design.k_ob),
        "eigenvalues_eq22_observer": [_pair(p) for p in design.verdict.observer],
        "eigenvalues_eq23_pfc": [_pair(p) for p in design.verdict.pfc],
        "stable": design.verdict.stable,
        "first_move": {
            "reference_step": design.first_move.step,
            "pwm": design.first_move.pwm,
            "pwm_limit": design.first_move.pwm_limit,
            "factor": design.first_move.factor,
            "max_factor": design.first_move.max_factor,
        },
    }
    if raw is not None:
        body["registers_raw"] = raw
    if search is not None:
        body["horizon_search"] = [
            {
                "n": c.n,
                "distance": c.distance,
                "time_constant_error": c.time_constant_error,
                "parasitic_ratio": c.parasitic_ratio,
                "stable": c.stable,
                "poles": [_pair(p) for p in c.poles],
            }
            for c in search.candidates
        ]
        body["horizon_search_chosen"] = search.chosen.n
    if responses:
        body["linear_step"] = {
            name: {"step": r.step, **linear_step_info(r), "max_abs_pwm": float(np.max(np.abs(r.u)))}
            for name, r in responses.items()
        }
    return _finite(body)


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _f4(value: float | None) -> str:
    """A search figure for the table: 4 decimals, 'inf' for none (a mode on or outside the unit circle has
    no time constant)."""
    return "inf" if value is None or not math.isfinite(value) else f"{value:.4f}"


def _s(value: float | None) -> str:
    """A time in s for a table: 3 decimals, '-' for none (never reached / not settled)."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.3f}"


def _c(z: complex) -> str:
    return f"{z.real:.4f}" if abs(z.imag) < 1e-12 else f"{z.real:.4f}{z.imag:+.4f}j"


def plot_step(path: Path, responses: dict[str, StepResponse], unit: str) -> Path:
    """The linear closed-loop step responses (output and PWM) on the design's own model."""
    fig, (ax_y, ax_u) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, r in responses.items():
        ax_y.plot(r.time_s, r.y, label=f"{name}: step {r.step:g} {unit}")
        ax_y.axhline(r.step, color="0.7", lw=0.6, ls="--")
        ax_u.plot(r.time_s, r.u, label=name)
    ax_y.set_ylabel(f"output ({unit})" if unit else "output")
    ax_u.set_ylabel("PWM")
    ax_u.set_xlabel("time (s)")
    ax_y.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


def design_markdown(body: dict[str, Any], unit: str) -> str:
    """The design report: parameters, gains, eigenvalues and verdict, first move, linear step figures."""
    fm = body["first_move"]
    lines = [
        f"# PFC-O design, {body['bank']} bank",
        "",
        f"- model: {body.get('model_file') or '(in memory)'}; A row {body['a']}, C row {body['c']}, "
        f"Ts {body['ts']} s",
        f"- law: {body['law']}; psi = {body['psi']}, coincidence point n = {body['n']}, S = {body['s']:.9g}",
        f"- Kc = {body['kc']}, Pc = {body['pc']:.9g}",
        f"- observer poles {[complex(*p) for p in body['observer_poles']]}, K_ob = {body['k_ob']}",
        "- eq (22) observer eigenvalues: "
        + ", ".join(_c(complex(*p)) for p in body["eigenvalues_eq22_observer"])
        + (
            " (offset-free law: the independent model's open-loop poles)"
            if body["law"] == "offset_free"
            else ""
        ),
        f"- eq (23) PFC-loop eigenvalues: {', '.join(_c(complex(*p)) for p in body['eigenvalues_eq23_pfc'])}",
        f"- verdict: {'stable' if body['stable'] else 'UNSTABLE'}",
        f"- first move for a {fm['reference_step']:g} {unit} step from rest: {fm['pwm']:.1f} PWM = "
        f"{fm['factor']:.2f} x the limit {fm['pwm_limit']:g} (allowed {fm['max_factor']:g} x)",
    ]
    if "horizon_search" in body:
        lines += [
            "",
            "## Coincidence point search (Section 3.1)",
            "",
            "| n | distance | dominant time-constant error | slowest other mode / tau(psi) | stable |",
            "|---|---|---|---|---|",
        ]
        for row in body["horizon_search"]:
            mark = " **(closest)**" if row["n"] == body["horizon_search_chosen"] else ""
            lines.append(
                f"| {row['n']}{mark} | {_f4(row['distance'])} | {_f4(row['time_constant_error'])} | "
                f"{_f4(row['parasitic_ratio'])} | {'yes' if row['stable'] else 'no'} |"
            )
    if "linear_step" in body:
        lines += [
            "",
            "## Linear closed loop on the model",
            "",
            "| case | step | rise (s) | settling (s) | overshoot % | max abs PWM |",
            "|---|---|---|---|---|---|",
        ]
        for name, r in body["linear_step"].items():
            lines.append(
                f"| {name} | {r['step']:g} {unit} | {_s(r['rise_s'])} | {_s(r['settling_s'])} | "
                f"{r['overshoot_pct']:.2f} | {r['max_abs_pwm']:.1f} |"
            )
        lines += ["", f"![linear step]({STEP_PNG})"]
    if "verify_step" in body:
        v = body["verify_step"]
        lines += [
            "",
            f"## On the board: a {v['step']:g} {unit} step, the gains it had beside the new ones",
            "",
            f"Runs in `{v['db']}`; rise 10-90 %, settling 2 % of the reference step, %e_ss over the last "
            "0.5 s (bench.report.metrics conventions).",
            "",
            "| gains | run | rise (s) | settling (s) | overshoot % | e_ss % |",
            "|---|---|---|---|---|---|",
        ]
        for label in ("before", "after"):
            r = v[label]
            lines.append(
                f"| {label} | {r['run_id']} | {_s(r['rise_s'])} | {_s(r['settling_s'])} | "
                f"{r['overshoot_pct']:.2f} | {r['ess_pct']:.3f} |"
            )
    return "\n".join(lines) + "\n"
