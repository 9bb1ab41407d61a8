"""Identify a physical plant the paper's way, measure where its speed comes from, compare with eq (6)/(7).

Position (eq 6): a +-255 square wave with the rod free around ``--centre-mm`` (default mid-stroke). Each
period extends for a random 0.25-0.45 s; the retraction that follows lasts as long as the speeds measured
over the previous period say it takes to come back, plus a steering of the offset from the centre (an
open-loop square wave whose duty is re-balanced every period, so the rod neither drifts into a stop nor
is held). Two periods are run before recording (out of vented chambers the first stroke lunges).

Force (eq 7): the rod clamped at ``--clamp-mm``, 1 s at the operating duty, then a PRBS of +-20 counts
around it (clock 4 samples), the force read through eq 40 from the ADC count.

Both: ARX 3-3-1 by least squares (``bench.identify``) on an estimation run, the operating point (means
of input and output, MATLAB ``getTrend``) of the estimation run removed from both runs, and the simulation
fit of eq 5 on a separate validation run of the same experiment with another seed. Velocity gain
B(1)/A'(1) with the near-1 pole divided out, DC gain B(1)/A(1), poles. Every figure is read from the
samples; nothing here knows the plant's parameters except to build it.

Speed from flow: the steady full-PWM speed in both directions mid-stroke, the same with the viscous
coefficient halved, and the friction the model computes at that speed against the maximum force.

Usage: ``python3 scripts/calibrate_plant.py [--params FILE] [--clamp-mm 30] [--centre-mm 100]
[--plot-dir docs/figures/plant] [--json]`` (about 10 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.identify import ArxModel, compare, dc_gain, fit_arx, poles, velocity_gain
from emulator.plant import count_to_force_n, load_params, make_plant
from emulator.plant.params import PAPER_FORCE_ARX, PAPER_POSITION_ARX
from emulator.plant.physical import PhysicalPlant
from emulator.plant.physical_params import PhysicalParams
from protocol.constants import POSITION_COUNT_MM, PWM_MAX, TICK_PERIOD_S

FloatArray = npt.NDArray[np.float64]

SQUARE_HALF_PERIOD_S = (0.25, 0.45)
SQUARE_DURATION_S = 40.0
SQUARE_STEER = 0.7
"""Fraction of the offset from the centre that each retraction takes back (the period's re-balancing)."""
SQUARE_WARM_UP_PERIODS = 2
NOMINAL_SPEED_MM_S = 155.0
"""Only the first period's guess of the speeds; every later period uses the speeds it measured."""
MIN_HALF_PERIOD_S = 0.1
CLOSE_SEARCH = 0.05
PRBS_CLOCK_SAMPLES = 4
PRBS_DURATION_S = 40.0
PRBS_AMPLITUDE_PWM = 20
SETTLE_S = 1.0
SQUARE_SEED = 1
PRBS_SEED = 2
VALIDATION_SEED_STEP = 1
"""The validation run of estimation seed s is the run with seed s + this (a separate excitation)."""

DEFAULT_CENTRE_MM = 100.0
DEFAULT_CLAMP_MM = 30.0
"""Where the force identification clamps the rod: the paper's 'fixed position' (docs/plant.md)."""
DEFAULT_FORCE_OPERATING_PWM = 65
"""The operating duty of the force PRBS, the paper campaign's (45..85 counts: above the valves' dead zone)."""

REVERSAL_MOVE_MM = 0.5
"""How far the rod must have moved the new way for a reversal to count as done (reversal_delays_s)."""
SPEED_TAIL = 0.4
"""The part of each square-wave half period over which its steady speed is read."""

TARGETS = {"gain_rel_tol": 0.15, "pole_abs_tol": 0.03, "fit_min_percent": 90.0}
"""The identification targets: gains within 15 % of eq 6/7, dominant poles within 0.03, fit >= 90 %."""


def _at(params: PhysicalParams, *, position_mm: float, clamped: bool) -> PhysicalParams:
    initial = dataclasses.replace(params.initial, position_mm=position_mm, clamped=clamped)
    return dataclasses.replace(params, initial=initial)


def _encoder_mm(plant: PhysicalPlant) -> float:
    return plant.position_counts * POSITION_COUNT_MM


def square_wave_record(
    params: PhysicalParams, seed: int = SQUARE_SEED, centre_mm: float = DEFAULT_CENTRE_MM
) -> tuple[FloatArray, FloatArray]:
    """(u, y): the +-255 square wave around ``centre_mm`` (module docstring); y in mm from the centre."""
    plant = make_plant("nonlinear", _at(params, position_mm=centre_mm, clamped=False), seed=seed)
    assert isinstance(plant, PhysicalPlant)
    rng = np.random.default_rng(seed)
    n_total = round(SQUARE_DURATION_S / TICK_PERIOD_S)
    u: list[float] = []
    y: list[float] = []
    v_ext = v_ret = NOMINAL_SPEED_MM_S
    period = 0
    while len(u) < n_total:
        t_ext = rng.uniform(*SQUARE_HALF_PERIOD_S)
        offset = _encoder_mm(plant) + 0.5 * v_ext * t_ext - centre_mm
        t_ret = max(MIN_HALF_PERIOD_S, (v_ext * t_ext + SQUARE_STEER * offset) / v_ret)
        measured = []
        for sign, half in ((1, t_ext), (-1, t_ret)):
            n = max(1, round(half / TICK_PERIOD_S))
            start = _encoder_mm(plant)
            for _ in range(n):
                if period >= SQUARE_WARM_UP_PERIODS:
                    y.append(_encoder_mm(plant))
                    u.append(sign * PWM_MAX)
                plant.step(sign * PWM_MAX)
            measured.append(abs(_encoder_mm(plant) - start) / (n * TICK_PERIOD_S))
        if min(measured) > 1.0:  # a period that moved: its speeds re-balance the next one
            v_ext, v_ret = 0.5 * (v_ext + measured[0]), 0.5 * (v_ret + measured[1])
        period += 1
    return np.array(u[:n_total]), np.array(y[:n_total]) - centre_mm


def prbs_record(
    params: PhysicalParams,
    seed: int = PRBS_SEED,
    clamp_mm: float = DEFAULT_CLAMP_MM,
    operating_pwm: int = DEFAULT_FORCE_OPERATING_PWM,
) -> tuple[FloatArray, FloatArray]:
    """(u, y): a PRBS of +-20 counts around ``operating_pwm``, rod clamped at ``clamp_mm``; u relative to the
    operating duty, y the eq (40) force in N. The first SETTLE_S at the operating duty is not recorded."""
    plant = make_plant("nonlinear", _at(params, position_mm=clamp_mm, clamped=True), seed=seed)
    for _ in range(round(SETTLE_S / TICK_PERIOD_S)):
        plant.step(operating_pwm)
    rng = np.random.default_rng(seed)
    n_total = round(PRBS_DURATION_S / TICK_PERIOD_S)
    bits = rng.integers(0, 2, size=n_total // PRBS_CLOCK_SAMPLES + 1)
    levels = np.repeat(np.where(bits > 0, 1, -1), PRBS_CLOCK_SAMPLES)[:n_total]
    u = (operating_pwm + PRBS_AMPLITUDE_PWM * levels).astype(float)
    y = np.empty(n_total)
    for k in range(n_total):
        y[k] = count_to_force_n(plant.force_count)
        plant.step(int(u[k]))
    return u - operating_pwm, y


def closed_window(u: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The record up to where the rod is nearest to where it started (searched in the last 5 %): over
    such a window the rod has no net displacement, so its mean input is the offset that balances the
    plant's unequal extend and retract speeds."""
    n = u.size
    lo = round(n * (1.0 - CLOSE_SEARCH))
    end = lo + int(np.argmin(np.abs(y[lo:] - y[0])))
    return u[:end], y[:end]


@dataclass(frozen=True)
class Identified:
    """One identified model against the paper's: the model, the validation data and its simulation."""

    model: ArxModel
    fit_percent: float
    u: FloatArray
    y: FloatArray
    y_model: FloatArray
    y_paper: FloatArray


def _paper_model(arx: Any) -> ArxModel:
    return ArxModel(a=np.array(arx.a), b=np.array(arx.b), nk=1, loss=float("nan"), n_samples=0)


def _identify(
    estimation: tuple[FloatArray, FloatArray], validation: tuple[FloatArray, FloatArray], paper: Any
) -> Identified:
    ue, ye = estimation
    uv, yv = validation
    u0, y0 = float(np.mean(ue)), float(np.mean(ye))  # the estimation run's operating point, for both
    model = fit_arx(ye - y0, ue - u0, 3, 3, 1)
    y_sim, fit = compare(model, yv - y0, uv - u0)
    y_paper = compare(_paper_model(paper), yv - y0, uv - u0)[0]
    return Identified(model, fit, uv - u0, yv - y0, y_sim, y_paper)


def identify_position(params: PhysicalParams, centre_mm: float = DEFAULT_CENTRE_MM) -> Identified:
    """Eq (6)'s experiment on ``params``: square wave, estimation seed 1, validation seed 2."""
    est = closed_window(*square_wave_record(params, SQUARE_SEED, centre_mm))
    val = square_wave_record(params, SQUARE_SEED + VALIDATION_SEED_STEP, centre_mm)
    return _identify(est, val, PAPER_POSITION_ARX)


def identify_force(
    params: PhysicalParams,
    clamp_mm: float = DEFAULT_CLAMP_MM,
    operating_pwm: int = DEFAULT_FORCE_OPERATING_PWM,
) -> Identified:
    """Eq (7)'s experiment on ``params``: PRBS with the rod clamped, estimation seed 2, validation seed 3."""
    est = prbs_record(params, PRBS_SEED, clamp_mm, operating_pwm)
    val = prbs_record(params, PRBS_SEED + VALIDATION_SEED_STEP, clamp_mm, operating_pwm)
    return _identify(est, val, PAPER_FORCE_ARX)


def _sorted_poles(model: ArxModel) -> list[complex]:
    return sorted((complex(z) for z in poles(model)), key=lambda z: -abs(z))


def _pole_text(z: complex) -> str:
    return f"{z.real:.4f}" if abs(z.imag) < 1e-9 else f"{z.real:.4f}{z.imag:+.4f}j"


def position_figures(ident: Identified) -> dict[str, Any]:
    """Velocity gain (mm/s at PWM 255), the integrator and velocity poles, fit; and eq (6)'s."""
    paper = _paper_model(PAPER_POSITION_ARX)
    ours, theirs = _sorted_poles(ident.model), _sorted_poles(paper)
    per_s = PWM_MAX / TICK_PERIOD_S
    return {
        "velocity_gain_mm_s_at_255": velocity_gain(ident.model) * per_s,
        "paper_velocity_gain_mm_s_at_255": velocity_gain(paper) * per_s,
        "integrator_pole": _pole_text(ours[0]),
        "velocity_pole": _pole_text(ours[1]),
        "paper_integrator_pole": _pole_text(theirs[0]),
        "paper_velocity_pole": _pole_text(theirs[1]),
        "velocity_pole_error": abs(ours[1] - theirs[1]),
        "integrator_pole_error": abs(ours[0] - theirs[0]),
        "validation_fit_percent": ident.fit_percent,
        "a": ident.model.a.tolist(),
        "b": ident.model.b.tolist(),
    }


def force_figures(ident: Identified) -> dict[str, Any]:
    """DC gain (N per count), the dominant pole, fit; and eq (7)'s."""
    paper = _paper_model(PAPER_FORCE_ARX)
    ours, theirs = _sorted_poles(ident.model), _sorted_poles(paper)
    return {
        "dc_gain_n_per_count": dc_gain(ident.model),
        "paper_dc_gain_n_per_count": dc_gain(paper),
        "dominant_pole": _pole_text(ours[0]),
        "paper_dominant_pole": _pole_text(theirs[0]),
        "dominant_pole_error": abs(ours[0] - theirs[0]),
        "validation_fit_percent": ident.fit_percent,
        "a": ident.model.a.tolist(),
        "b": ident.model.b.tolist(),
    }


def full_pwm_speed_mm_s(params: PhysicalParams, centre_mm: float = DEFAULT_CENTRE_MM) -> tuple[float, float]:
    """Steady speed at PWM +255 and -255 (mm/s) in the square wave of the position identification: the
    median over its half periods of the encoder speed over the last SPEED_TAIL of each half period (after
    the reversal's transient)."""
    u, y = square_wave_record(params, SQUARE_SEED, centre_mm)
    edges = np.r_[0, np.nonzero(np.diff(u))[0] + 1, u.size]
    speeds: dict[int, list[float]] = {1: [], -1: []}
    for a, b in itertools.pairwise(edges):
        n = b - a
        k = a + round((1.0 - SPEED_TAIL) * n)
        if b - 1 - k >= 3:
            speeds[int(np.sign(u[a]))].append((y[b - 1] - y[k]) / ((b - 1 - k) * TICK_PERIOD_S))
    return float(np.median(speeds[1])), float(np.median(speeds[-1]))


def reversal_delays_s(params: PhysicalParams, centre_mm: float = DEFAULT_CENTRE_MM) -> dict[str, float]:
    """Median time (s) from a reversal of the square wave until the encoder has moved REVERSAL_MOVE_MM the
    new way, per direction, and the same for eq (6) on the same input: where the position model's velocity
    lag comes from (the meter-out cylinder first has to bleed its driving chamber)."""
    u, y = square_wave_record(params, SQUARE_SEED, centre_mm)
    paper = compare(_paper_model(PAPER_POSITION_ARX), y - y[0], u - np.mean(u))[0] + y[0]
    out: dict[str, float] = {}
    for name, trace in (("plant", y), ("eq6", paper)):
        delays: dict[int, list[float]] = {1: [], -1: []}
        for k in np.nonzero(np.diff(u))[0] + 1:
            sign = int(np.sign(u[k]))
            ahead = sign * (trace[k:] - trace[k])
            moved = np.nonzero(ahead >= REVERSAL_MOVE_MM)[0]
            if moved.size:
                delays[sign].append(moved[0] * TICK_PERIOD_S)
        out[f"{name}_to_retract_s"] = float(np.median(delays[-1]))
        out[f"{name}_to_extend_s"] = float(np.median(delays[1]))
    return out


def first_stroke_peak_speed_mm_s(params: PhysicalParams, centre_mm: float = DEFAULT_CENTRE_MM) -> float:
    """The fastest encoder speed (mm/s, per sample) of the first full-PWM stroke out of vented chambers
    (the lunge a rod at rest makes before its exhausting chamber has built up pressure)."""
    plant = make_plant("nonlinear", _at(params, position_mm=centre_mm, clamped=False))
    assert isinstance(plant, PhysicalPlant)
    last, fastest = _encoder_mm(plant), 0.0
    for _ in range(round(0.4 / TICK_PERIOD_S)):
        plant.step(PWM_MAX)
        x = _encoder_mm(plant)
        fastest = max(fastest, (x - last) / TICK_PERIOD_S)
        last = x
    return fastest


def speed_from_flow(params: PhysicalParams, centre_mm: float = DEFAULT_CENTRE_MM) -> dict[str, Any]:
    """The full-PWM speeds, the same with half the viscous coefficient, and the friction at that speed."""
    out, back = full_pwm_speed_mm_s(params, centre_mm)
    friction = dataclasses.replace(params.friction, viscous_n_s_m=0.5 * params.friction.viscous_n_s_m)
    out_half, back_half = full_pwm_speed_mm_s(dataclasses.replace(params, friction=friction), centre_mm)
    model = PhysicalPlant(params).friction
    at_speed = [abs(model.force_n(s / 1000.0, 0.0)) for s in (out, back)]
    return {
        "speed_mm_s": [out, back],
        "speed_half_viscous_mm_s": [out_half, back_half],
        "speed_change_half_viscous": [out_half / out - 1.0, back_half / back - 1.0],
        "friction_at_speed_n": at_speed,
        "max_push_force_n": params.max_push_force_n,
        "friction_share_of_max_force": [f / params.max_push_force_n for f in at_speed],
        "first_stroke_peak_speed_mm_s": first_stroke_peak_speed_mm_s(params, centre_mm),
        "reversal_delays_s": reversal_delays_s(params, centre_mm),
    }


def calibrate(
    params: PhysicalParams,
    *,
    centre_mm: float = DEFAULT_CENTRE_MM,
    clamp_mm: float = DEFAULT_CLAMP_MM,
    operating_pwm: int = DEFAULT_FORCE_OPERATING_PWM,
) -> tuple[dict[str, Any], dict[str, Identified]]:
    """Every figure of this script (a JSON-ready mapping) and the identifications behind them."""
    pos = identify_position(params, centre_mm)
    force = identify_force(params, clamp_mm, operating_pwm)
    result = {
        "centre_mm": centre_mm,
        "clamp_mm": clamp_mm,
        "force_operating_pwm": operating_pwm,
        "position": position_figures(pos),
        "force": force_figures(force),
        "speed": speed_from_flow(params, centre_mm),
        "targets": TARGETS,
    }
    return result, {"position": pos, "force": force}


def verdicts(result: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(figure, paper, ours, verdict) rows against TARGETS and the speed-from-flow criteria."""
    pos, force, speed = result["position"], result["force"], result["speed"]
    tol, pole_tol, fit_min = TARGETS["gain_rel_tol"], TARGETS["pole_abs_tol"], TARGETS["fit_min_percent"]

    def ok(flag: bool) -> str:
        return "green" if flag else "red"

    vg, vg_p = pos["velocity_gain_mm_s_at_255"], pos["paper_velocity_gain_mm_s_at_255"]
    g, g_p = force["dc_gain_n_per_count"], force["paper_dc_gain_n_per_count"]
    change = max(abs(c) for c in speed["speed_change_half_viscous"])
    share = max(speed["friction_share_of_max_force"])
    return [
        ("position velocity gain (mm/s at 255)", f"{vg_p:.1f}", f"{vg:.1f}", ok(abs(vg / vg_p - 1) <= tol)),
        (
            "position integrator pole",
            pos["paper_integrator_pole"],
            pos["integrator_pole"],
            ok(pos["integrator_pole_error"] <= pole_tol),
        ),
        (
            "position velocity pole",
            pos["paper_velocity_pole"],
            pos["velocity_pole"],
            ok(pos["velocity_pole_error"] <= pole_tol),
        ),
        (
            "position validation fit (%)",
            "> 90",
            f"{pos['validation_fit_percent']:.1f}",
            ok(pos["validation_fit_percent"] >= fit_min),
        ),
        ("force DC gain (N/count)", f"{g_p:.3f}", f"{g:.3f}", ok(abs(g / g_p - 1) <= tol)),
        (
            "force dominant pole",
            force["paper_dominant_pole"],
            force["dominant_pole"],
            ok(force["dominant_pole_error"] <= pole_tol),
        ),
        (
            "force validation fit (%)",
            "> 90",
            f"{force['validation_fit_percent']:.1f}",
            ok(force["validation_fit_percent"] >= fit_min),
        ),
        (
            "full-PWM speed out / in (mm/s)",
            "~155",
            "{:.0f} / {:.0f}".format(*(abs(s) for s in speed["speed_mm_s"])),
            "-",
        ),
        ("speed change, viscous halved", "< 10 %", f"{100 * change:.1f} %", ok(change < 0.10)),
        ("friction at full speed / max force", "< 20 %", f"{100 * share:.1f} %", ok(share < 0.20)),
    ]


def table(rows: list[tuple[str, str, str, str]]) -> str:
    """A markdown table of verdict rows."""
    lines = ["| figure | paper | ours | verdict |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return "\n".join(lines)


def plot(idents: dict[str, Identified], result: dict[str, Any], plot_dir: Path) -> list[Path]:
    """PNG figures of the validation data, the identified model's simulation and eq (6)/(7)'s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot_dir.mkdir(parents=True, exist_ok=True)
    labels = {
        "position": (
            "position - operating point (mm)",
            f"square wave +-255, rod free around {result['centre_mm']:g} mm",
            "eq (6)",
        ),
        "force": (
            "force - operating point (N)",
            f"PRBS {result['force_operating_pwm']} +- {PRBS_AMPLITUDE_PWM}, "
            f"rod clamped at {result['clamp_mm']:g} mm",
            "eq (7)",
        ),
    }
    paths = []
    for name, ident in idents.items():
        ylabel, experiment, paper = labels[name]
        t = np.arange(ident.y.size) * TICK_PERIOD_S
        fig, (ax_y, ax_u) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, height_ratios=(3, 1))
        ax_y.plot(t, ident.y, label="plant (validation run)", lw=1.4)
        ax_y.plot(
            t, ident.y_model, "--", label=f"identified ARX 3-3-1, fit {ident.fit_percent:.1f} %", lw=1.2
        )
        ax_y.plot(t, ident.y_paper, ":", label=f"the paper's {paper} on the same input", lw=1.2)
        ax_y.set_ylabel(ylabel)
        ax_y.set_title(f"{name} identification: {experiment}")
        ax_y.legend(loc="upper right", fontsize=8)
        ax_y.grid(alpha=0.3)
        ax_u.step(t, ident.u, where="post", lw=0.8)
        ax_u.set_ylabel("PWM - mean")
        ax_u.set_xlabel("time (s)")
        ax_u.grid(alpha=0.3)
        fig.tight_layout()
        path = plot_dir / f"identification_{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, help="plant parameter file (TOML/JSON); default: built-in")
    parser.add_argument("--centre-mm", type=float, default=DEFAULT_CENTRE_MM, help="square wave centre")
    parser.add_argument("--clamp-mm", type=float, default=DEFAULT_CLAMP_MM, help="force identification clamp")
    parser.add_argument("--force-operating-pwm", type=int, default=DEFAULT_FORCE_OPERATING_PWM)
    parser.add_argument("--plot-dir", type=Path, help="write PNG figures of data vs model here")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON only")
    args = parser.parse_args(argv)
    params = load_params(args.params) if args.params else PhysicalParams()
    result, idents = calibrate(
        params, centre_mm=args.centre_mm, clamp_mm=args.clamp_mm, operating_pwm=args.force_operating_pwm
    )
    if args.json:
        print(json.dumps(result))
        return 0
    print(table(verdicts(result)))
    if args.plot_dir:
        for path in plot(idents, result, args.plot_dir):
            print(f"wrote {path}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
