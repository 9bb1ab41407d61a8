"""Benchmark the physical plant with its mechanisms on: simulated seconds per wall second against scipy's
solve_ivp on the same equations, at matched accuracy over the whole run.

The plant is the default one with every mechanism on: valve armatures that take time to open and close,
supply lines with their restriction and volume, port restrictions (a mechanism the default leaves off is
switched on at :data:`MECHANISMS_ON`'s values; the benchmark prints which). Three inputs, each
``--seconds`` long: the rod free under a +-255 square wave steered about mid-stroke (the accuracy run), the
rod clamped under a PRBS around PWM 62, and full PWM into each end stop.

Accuracy: the largest position error over the WHOLE free run against the same fixed-step scheme at a 100x
smaller step. solve_ivp (:mod:`emulator.plant.ode`: the same equations, the valves as exact functions of
time; LSODA, RK45 and BDF in one call for the run, LSODA also one call per sample) walks a tolerance
ladder from rtol 1e-2 down and keeps, per configuration, the loosest tolerance that is at least as
accurate over the whole run (a rung still running after :data:`RUNG_WALL_LIMIT_S`, or after twice the
fastest accurate configuration so far, is stopped and ends that configuration's ladder: it is slower than
the best by far). Then the fixed-step plant and the fastest
accurate configuration are run alternately, ``--repeats`` times (so the machine's load falls on both
alike), and the medians compared.

The C plant (``--plant-impl c``, emulator/cplant: the same equations, scheme and parameters, its
integrator compiled) runs the same three inputs in the same alternation, its accuracy taken against the
same reference over the whole free run.

Goals: the Python plant at least 100x real time and 3x the best solve_ivp configuration (the fidelity
issue); the C plant at least 1000x real time and 10x the best solve_ivp at matched accuracy over the whole
run (the speed issue), the Python plant's figure beside it. ``passed`` is the C plant's goal;
``passed_python`` the Python plant's.

Usage: ``python3 benchmarks/bench_plant.py [--seconds 10] [--repeats 5]``; last line: one JSON object.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from emulator.cplant.plant import CPhysicalPlant
from emulator.plant.ode import PlantOde
from emulator.plant.paths import ChamberPaths
from emulator.plant.physical import PhysicalPlant
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.units import MM_PER_M
from emulator.plant.valves import PWM_START, initial_armatures, sample_motion
from protocol.constants import PWM_MAX

GOAL_REALTIME = 100.0
GOAL_SPEEDUP = 3.0
GOAL_C_REALTIME = 1000.0
GOAL_C_SPEEDUP = 10.0
REFERENCE_STEP_DIVISOR = 100
HALF_PERIOD_S = 0.3
CENTRE_GAIN_S_PER_MM = 0.002
PRBS_CLOCK = 4
PRBS_LEVELS = (22, 102)
RTOL_LADDER = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 1e-5, 1e-6)
ATOL_SCALE = (
    1e-2,
    1e-2,
    1e-6,
    1e-6,
    1e-6,
    1e-6,
)  # x (m), v (m/s), m1, m2, mL1, mL2 (kg): atol = rtol * scale
CONFIGURATIONS = (("LSODA", True), ("LSODA", False), ("RK45", True), ("BDF", True))
"""(method, one call for the run) of solve_ivp tried; one call per sample otherwise."""
RUNG_WALL_LIMIT_S = 15.0
"""Wall time after which a ladder rung is stopped (from inside solve_ivp) and its configuration given up."""
BEST_SO_FAR_FACTOR = 2.0
"""A rung is also stopped at this multiple of the fastest accurate configuration's wall time so far."""

MECHANISMS_ON: dict[str, dict[str, float]] = {
    "valves": {
        "opening_time_1_s": 0.003,
        "opening_time_2_s": 0.003,
        "closing_time_1_s": 0.002,
        "closing_time_2_s": 0.002,
    },
    "supply": {
        "line_conductance_1_dm3_s_bar": 0.1,
        "line_conductance_2_dm3_s_bar": 0.1,
        "line_volume_1_cm3": 5.0,
        "line_volume_2_cm3": 5.0,
        "port_conductance_1_dm3_s_bar": 0.3,
        "port_conductance_2_dm3_s_bar": 0.3,
    },
}
"""Values a mechanism the default plant leaves off (0) is switched on at."""


def with_mechanisms(params: PhysicalParams) -> tuple[PhysicalParams, list[str]]:
    """``params`` with every mechanism on (module docstring) and the names switched on here."""
    switched = []
    sections = {}
    for section, values in MECHANISMS_ON.items():
        current = getattr(params, section)
        changes = {k: v for k, v in values.items() if getattr(current, k) == 0.0}
        switched += [f"{section}.{k}" for k in changes]
        sections[section] = dataclasses.replace(current, **changes)
    return dataclasses.replace(params, **sections), switched


def held_at_rest(params: PhysicalParams) -> PhysicalParams:
    """Started mid-stroke as a held rod is: chamber 2 at supply, chamber 1 at the pressure that balances it,
    so the first stroke is not a lunge out of vented chambers."""
    p2 = params.air.supply_pa
    p1 = (p2 * params.area_2_m2 + params.air.atmosphere_pa * params.rod_area_m2) / params.area_1_m2
    initial = dataclasses.replace(params.initial, pressure_1_pa=p1, pressure_2_pa=p2)
    return dataclasses.replace(params, initial=initial)


def free_input(params: PhysicalParams, n: int) -> list[int]:
    """A +-255 square wave whose half periods steer the rod back to mid stroke (recorded on the plant)."""
    plant = PhysicalPlant(params)
    centre = params.cylinder.stroke_mm / 2.0
    u: list[int] = []
    sign = 1
    while len(u) < n:
        half = HALF_PERIOD_S - sign * CENTRE_GAIN_S_PER_MM * (plant.position_mm - centre)
        for _ in range(max(1, round(half / plant.ts_s))):
            if len(u) == n:
                break
            u.append(sign * PWM_MAX)
            plant.step(sign * PWM_MAX)
        sign = -sign
    return u


def clamped_input(n: int, seed: int = 3) -> list[int]:
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2, size=n // PRBS_CLOCK + 1)
    return [PRBS_LEVELS[int(b)] for b in np.repeat(bits, PRBS_CLOCK)[:n]]


def stops_input(n: int) -> list[int]:
    return [PWM_MAX if k < n // 2 else -PWM_MAX for k in range(n)]


def run_fixed(
    params: PhysicalParams, u: list[int], plant_type: type[PhysicalPlant] = PhysicalPlant
) -> tuple[float, np.ndarray]:
    """(wall time, position in mm after each sample) of one run of the fixed-step plant (``plant_type``:
    the Python one or the C one), from its construction (a cold valve-schedule cache) to the last sample."""
    xs = np.empty(len(u))
    plant = plant_type(params)
    t0 = time.perf_counter()
    for k, duty in enumerate(u):
        plant.step(duty)
        xs[k] = plant.position_mm
    return time.perf_counter() - t0, xs


def motions(params: PhysicalParams, u: list[int]) -> list[Any]:
    """Every sample's armature motion (the same valve model the plant runs)."""
    setup = ChamberPaths(params).valve_setup(params.integrator.sample_time_s, params.integrator.max_step_s)
    pwm, arm = PWM_START, initial_armatures(setup.layout)
    out = []
    for duty in u:
        m, pwm, arm = sample_motion(duty, pwm, arm, setup)
        out.append(m)
    return out


class _PastDeadline(Exception):
    """A solve_ivp run passed its wall-time allowance (raised from inside its right-hand side)."""


def run_ivp(
    params: PhysicalParams,
    u: list[int],
    plan: list[Any],
    method: str,
    rtol: float,
    single_call: bool,
    deadline_s: float = float("inf"),
) -> tuple[float, np.ndarray, bool]:
    """(wall time, position in mm after each sample, success) of solve_ivp on :class:`PlantOde`; a run
    still going after ``deadline_s`` of wall time is stopped from inside its right-hand side (success
    False, wall time the allowance): one stiff rung once ran for minutes, and checking only after it
    returned let the ladder pass the benchmark's five minutes."""
    plant0 = PhysicalPlant(params)
    ode = PlantOde(params)
    y0 = [params.initial.position_mm / MM_PER_M, 0.0, *plant0.air_masses_kg]
    for m, line in zip(plant0.line_masses_kg, (ode.line1, ode.line2), strict=True):
        if line is not None:
            y0.append(m)
    ts = params.integrator.sample_time_s
    atol = [rtol * s for s in ATOL_SCALE[: len(y0)]]
    t_samples = [(k + 1) * ts for k in range(len(u))]
    t0 = time.perf_counter()
    stop_at = t0 + deadline_s
    try:
        if single_call:
            xs, ok = _ivp_one_call(ode, plan, y0, t_samples, method, rtol, atol, stop_at)
        else:
            xs, ok = _ivp_per_sample(ode, plan, y0, ts, method, rtol, atol, stop_at)
    except _PastDeadline:
        return deadline_s, np.full(len(u), np.nan), False
    return time.perf_counter() - t0, xs, ok


def _ivp_one_call(
    ode: PlantOde,
    plan: list[Any],
    y0: list[float],
    t_samples: list[float],
    method: str,
    rtol: float,
    atol: list[float],
    stop_at: float,
) -> tuple[np.ndarray, bool]:
    """One solve_ivp call over the whole run, the sample's valve motion looked up at each evaluation."""
    ts = t_samples[0]
    starts = [k * ts for k in range(len(plan))]
    clock = time.perf_counter

    def rhs(t: float, y: list[float]) -> list[float]:
        if clock() > stop_at:
            raise _PastDeadline
        k = min(max(bisect.bisect_right(starts, t) - 1, 0), len(plan) - 1)
        ode.set_sample(plan[k], starts[k])
        return ode.rhs(t, y)

    sol = solve_ivp(rhs, (0.0, t_samples[-1]), y0, method=method, rtol=rtol, atol=atol, t_eval=t_samples)
    ok = sol.status == 0 and sol.y.shape[1] == len(plan)
    return (sol.y[0] * MM_PER_M if ok else np.full(len(plan), np.nan)), ok


def _ivp_per_sample(
    ode: PlantOde,
    plan: list[Any],
    y0: list[float],
    ts: float,
    method: str,
    rtol: float,
    atol: list[float],
    stop_at: float,
) -> tuple[np.ndarray, bool]:
    """One solve_ivp call per sample, as a sampled controller would step a plant."""
    clock = time.perf_counter

    def rhs(t: float, y: list[float]) -> list[float]:
        if clock() > stop_at:
            raise _PastDeadline
        return ode.rhs(t, y)

    xs = np.empty(len(plan))
    y = y0
    for k in range(len(plan)):
        ode.set_sample(plan[k], k * ts)
        sol = solve_ivp(rhs, (k * ts, (k + 1) * ts), y, method=method, rtol=rtol, atol=atol)
        if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
            xs[k:] = np.nan
            return xs, False
        y = list(sol.y[:, -1])
        xs[k] = y[0] * MM_PER_M
    return xs, True


def ladders(
    params: PhysicalParams, u: list[int], plan: list[Any], x_ref: np.ndarray, err_fixed: float
) -> list[dict[str, Any]]:
    """Each solve_ivp configuration's tolerance ladder (:func:`tolerance_ladder`), in
    :data:`CONFIGURATIONS` order."""
    chosen: list[dict[str, Any]] = []
    for method, single in CONFIGURATIONS:
        # a rung slower than twice the fastest accurate configuration so far cannot become the best:
        # tighter rungs only take longer
        so_far = [c["walls"][0] for c in chosen if c["as_accurate"]]
        allowance = min([RUNG_WALL_LIMIT_S, *(BEST_SO_FAR_FACTOR * w for w in so_far)])
        chosen.append(tolerance_ladder(params, u, plan, method, single, x_ref, err_fixed, allowance))
    return chosen


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=5, help="alternating repeats of each side")
    args = parser.parse_args(argv)
    params, switched = with_mechanisms(PhysicalParams())
    params = held_at_rest(params)
    print(
        "mechanisms switched on for the benchmark:", ", ".join(switched) or "none (the default has them all)"
    )
    n = round(args.seconds / params.integrator.sample_time_s)
    u_free = free_input(params, n)
    err_fixed, x_ref = fixed_step_error(params, u_free, args.seconds)
    err_c, c_vs_python_mm = c_plant_error(params, u_free, x_ref)
    plan = motions(params, u_free)
    chosen = ladders(params, u_free, plan, x_ref, err_fixed)
    accurate = [c for c in chosen if c["as_accurate"]]
    best = min(accurate, key=lambda c: c["walls"][0]) if accurate else None
    if best is not None:
        best["walls"] = []  # measured again below, alternately with the fixed step
    # only the best again: the others' ladder run shows them slower (alternating all took 36 min)
    walls, c_walls = alternate_runs(params, u_free, plan, [best] if best else [], n, args.repeats)
    rt = {name: args.seconds / statistics.median(w) for name, w in walls.items()}
    rt_c = {name: args.seconds / statistics.median(w) for name, w in c_walls.items()}
    for c in chosen:
        c["realtime_factor"] = args.seconds / statistics.median(c["walls"])
        c["runs"] = len(c.pop("walls"))
    speedup = rt["free"] / best["realtime_factor"] if best else float("inf")
    speedup_c = rt_c["free"] / best["realtime_factor"] if best else float("inf")
    matched = err_c <= err_fixed  # the solve_ivp rung chosen for the Python plant's accuracy holds for C
    c_goal_met = rt_c["free"] >= GOAL_C_REALTIME and speedup_c >= GOAL_C_SPEEDUP and matched
    for name, value in rt.items():
        print(
            f"  fixed step {name:8s} Python {value:8.1f}, C {rt_c[name]:8.1f} x real time "
            f"(C/Python {rt_c[name] / value:.1f}x; median of {args.repeats})"
        )
    if best:
        print(
            f"best solve_ivp as accurate: {best['method']} {best['calls']} rtol {best['rtol']:g}, "
            f"{best['realtime_factor']:.1f} x real time; the fixed step is {speedup:.2f}x faster "
            f"(goal: >= {GOAL_REALTIME:g}x real time and >= {GOAL_SPEEDUP:g}x solve_ivp)"
        )
        print(
            f"the C plant: {rt_c['free']:.1f} x real time, {speedup_c:.1f}x the best solve_ivp at matched "
            f"accuracy over the whole run (goal: >= {GOAL_C_REALTIME:g}x real time and >= "
            f"{GOAL_C_SPEEDUP:g}x solve_ivp)"
        )
    print(
        json.dumps(
            {
                "realtime_factor": rt["free"],
                "realtime_factor_clamped": rt["clamped"],
                "realtime_factor_stops": rt["stops"],
                "solve_ivp_best_realtime_factor": best["realtime_factor"] if best else None,
                "solve_ivp_best": f"{best['method']} {best['calls']} rtol={best['rtol']:g}" if best else None,
                "speedup_vs_solve_ivp": speedup,
                "max_position_error_mm": err_fixed,
                "error_over_s": args.seconds,
                "mechanisms_switched_on": switched,
                "goal_realtime_factor": GOAL_REALTIME,
                "goal_speedup": GOAL_SPEEDUP,
                "passed_python": rt["free"] >= GOAL_REALTIME and speedup >= GOAL_SPEEDUP,
                "c_realtime_factor": rt_c["free"],
                "c_realtime_factor_clamped": rt_c["clamped"],
                "c_realtime_factor_stops": rt_c["stops"],
                "c_speedup_vs_solve_ivp": speedup_c,
                "c_over_python": rt_c["free"] / rt["free"],
                "c_max_position_error_mm": err_c,
                "c_vs_python_max_mm": c_vs_python_mm,
                "goal_c_realtime_factor": GOAL_C_REALTIME,
                "goal_c_speedup": GOAL_C_SPEEDUP,
                "passed": c_goal_met,
                "solve_ivp": chosen,
            }
        )
    )
    return 0


def fixed_step_error(params: PhysicalParams, u: list[int], seconds: float) -> tuple[float, np.ndarray]:
    """(largest position error in mm of the fixed step over the whole run, the reference positions): the
    reference is the same scheme at a :data:`REFERENCE_STEP_DIVISOR` times smaller step; printed."""
    _, x_fixed = run_fixed(params, u)
    ref = dataclasses.replace(
        params,
        integrator=dataclasses.replace(
            params.integrator, max_step_s=params.integrator.max_step_s / REFERENCE_STEP_DIVISOR
        ),
    )
    _, x_ref = run_fixed(ref, u)
    err_fixed = float(np.max(np.abs(x_fixed - x_ref)))
    print(
        f"fixed step {params.integrator.max_step_s * 1e3:g} ms: max |x - x_ref| over the whole "
        f"{seconds:g} s = {err_fixed:.4f} mm (reference step {ref.integrator.max_step_s * 1e6:g} us; "
        f"rod within {x_ref.min():.1f}..{x_ref.max():.1f} mm)"
    )
    return err_fixed, x_ref


def c_plant_error(params: PhysicalParams, u: list[int], x_ref: np.ndarray) -> tuple[float, float]:
    """(largest position error in mm of the C plant against the reference over the whole run, its largest
    difference from the Python plant); printed."""
    _, x_c = run_fixed(params, u, CPhysicalPlant)
    _, x_python = run_fixed(params, u)
    err_c = float(np.max(np.abs(x_c - x_ref)))
    c_vs_python = float(np.max(np.abs(x_c - x_python)))
    print(f"C plant: max |x - x_ref| = {err_c:.4f} mm, max |x_C - x_Python| = {c_vs_python:.2e} mm")
    return err_c, c_vs_python


def tolerance_ladder(
    params: PhysicalParams,
    u: list[int],
    plan: list[Any],
    method: str,
    single: bool,
    x_ref: np.ndarray,
    err_fixed: float,
    allowance_s: float,
) -> dict[str, Any]:
    """One solve_ivp configuration down :data:`RTOL_LADDER`: the first rung at least as accurate as the fixed
    step over the whole run (or the last tried, when a rung is stopped at ``allowance_s`` of wall time);
    printed."""
    found = None
    for rtol in RTOL_LADDER:
        wall, xs, ok = run_ivp(params, u, plan, method, rtol, single, allowance_s)
        err = float(np.max(np.abs(xs - x_ref))) if ok else float("inf")
        found = {
            "method": method,
            "calls": "single" if single else "per_sample",
            "rtol": rtol,
            "max_position_error_mm": err,
            "as_accurate": err <= err_fixed,
            "walls": [wall],
        }
        if found["as_accurate"] or wall >= allowance_s:
            break
    assert found is not None
    print(
        f"  solve_ivp {method:5s} {found['calls']:10s}: rtol {found['rtol']:.0e}, error "
        f"{found['max_position_error_mm']:.4f} mm, {found['walls'][0]:.2f} s"
        f"{'' if found['as_accurate'] else f' (not as accurate within {allowance_s:.1f} s of wall time)'}"
    )
    return found


def alternate_runs(
    params: PhysicalParams,
    u_free: list[int],
    plan: list[Any],
    accurate: list[dict[str, Any]],
    n: int,
    repeats: int,
) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """The Python and the C fixed step's wall times on their three inputs (free, clamped, into the stops),
    run alternately with the solve_ivp configurations ``accurate`` (the best one: its wall times are
    appended to its ``walls``), so the machine's load falls on all alike."""
    clamped = dataclasses.replace(params, initial=dataclasses.replace(params.initial, clamped=True))
    u_clamped, u_stops = clamped_input(n), stops_input(n)
    walls: dict[str, list[float]] = {"free": [], "clamped": [], "stops": []}
    c_walls: dict[str, list[float]] = {"free": [], "clamped": [], "stops": []}
    for repeat in range(repeats):
        sides = ["fixed", "c", "ivp"] if repeat % 2 == 0 else ["ivp", "c", "fixed"]
        for side in sides:
            if side in ("fixed", "c"):
                kind, into = (PhysicalPlant, walls) if side == "fixed" else (CPhysicalPlant, c_walls)
                into["free"].append(run_fixed(params, u_free, kind)[0])
                into["clamped"].append(run_fixed(clamped, u_clamped, kind)[0])
                into["stops"].append(run_fixed(params, u_stops, kind)[0])
            else:
                for c in accurate:
                    c["walls"].append(
                        run_ivp(params, u_free, plan, c["method"], c["rtol"], c["calls"] == "single")[0]
                    )
    return walls, c_walls


if __name__ == "__main__":
    raise SystemExit(main())
