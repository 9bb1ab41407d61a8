"""Benchmark the physical plant: simulated seconds per wall second, accuracy, and scipy's solve_ivp.

Runs the default physical plant in-process for a free rod (switched valves, a +-255 square wave kept
mid-stroke), clamped (a PRBS around PWM 62) and at the stops (full PWM into each end), measures the
fixed-step error against the same scheme at a 100x smaller step, and integrates the same equations
(:mod:`emulator.plant.ode`) with ``scipy.integrate.solve_ivp`` (LSODA and RK45, one call per constant
valve segment or one call for the whole run), each at the loosest tolerance that is at least as accurate
as the fixed-step integrator, in the same run. Speeds are the median of REPEATS runs (the chosen solve_ivp
configurations are re-run as often), so the printed ratio compares medians measured side by side. Last
line: one JSON object.

Usage: ``python3 benchmarks/bench_plant.py [--seconds 10] [--ivp-seconds 2]``
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from emulator.plant.ode import PlantOde
from emulator.plant.physical import PhysicalPlant
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.units import MM_PER_M
from emulator.plant.valves import schedule
from protocol.constants import PWM_MAX

REFERENCE_STEP_DIVISOR = 100
HALF_PERIOD_S = 0.3
CENTRE_GAIN_S_PER_MM = 0.002
PRBS_CLOCK = 4
PRBS_LEVELS = (22, 102)
RTOL_LADDER = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
ATOL_SCALE = (1e-2, 1e-2, 1e-6, 1e-6)  # x (m), v (m/s), m1, m2 (kg): atol = rtol * scale
REPEATS = 5


def held_at_rest(params: PhysicalParams) -> PhysicalParams:
    """The default plant started mid-stroke as a held rod is: chamber 2 at supply, chamber 1 at the
    pressure that balances it, so the first stroke is not a lunge out of vented chambers."""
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
    """A PRBS between two duties (clock PRBS_CLOCK samples)."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2, size=n // PRBS_CLOCK + 1)
    return [PRBS_LEVELS[int(b)] for b in np.repeat(bits, PRBS_CLOCK)[:n]]


def stops_input(n: int) -> list[int]:
    """Full PWM out for the first half, full PWM in for the second: the rod sits at each stop."""
    return [PWM_MAX if k < n // 2 else -PWM_MAX for k in range(n)]


def run_fixed(params: PhysicalParams, u: list[int]) -> tuple[float, np.ndarray]:
    """(median wall time of REPEATS runs, position trajectory in mm after each sample)."""
    walls = []
    xs = np.empty(len(u))
    for _ in range(REPEATS):
        plant = PhysicalPlant(params)
        t0 = time.perf_counter()
        for k, duty in enumerate(u):
            plant.step(duty)
            xs[k] = plant.position_mm
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), xs


def segment_plan(params: PhysicalParams, u: list[int]) -> tuple[list[float], list[tuple[float, ...]]]:
    """Boundaries (s) and weights of every constant valve segment over the run (same timing model)."""
    vp = params.valves
    ts = params.integrator.sample_time_s
    edges = [0.0]
    weights: list[tuple[float, ...]] = []
    c1 = c2 = 0.0
    for k, duty in enumerate(u):
        segs, c1, c2 = schedule(
            duty,
            c1,
            c2,
            layout=vp.layout,
            mode=vp.mode,
            sample_s=ts,
            period_s=vp.pwm_period_s,
            t_on=vp.opening_delay_s,
            t_off=vp.closing_delay_s,
        )
        t = k * ts
        for s in segs:
            t += s.duration_s
            edges.append(t)
            weights.append((s.supply_1, s.exhaust_1, s.supply_2, s.exhaust_2))
        edges[-1] = (k + 1) * ts
    return edges, weights


def run_ivp(
    params: PhysicalParams, u: list[int], method: str, rtol: float, single_call: bool
) -> tuple[float, np.ndarray, bool]:
    """(wall time, position in mm after each sample, success) of solve_ivp on :class:`PlantOde`."""
    plant0 = PhysicalPlant(params)
    m1, m2 = plant0.air_masses_kg
    y0 = [params.initial.position_mm / MM_PER_M, 0.0, m1, m2]
    ode = PlantOde(params)
    edges, weights = segment_plan(params, u)
    ts = params.integrator.sample_time_s
    atol = [rtol * s for s in ATOL_SCALE]
    t_samples = [(k + 1) * ts for k in range(len(u))]
    ok = True
    t0 = time.perf_counter()
    if single_call:

        def rhs(t: float, y: list[float]) -> list[float]:
            i = min(max(bisect.bisect_right(edges, t) - 1, 0), len(weights) - 1)
            ode.weights = weights[i]
            return ode.rhs(t, y)

        sol = solve_ivp(rhs, (0.0, t_samples[-1]), y0, method=method, rtol=rtol, atol=atol, t_eval=t_samples)
        ok = sol.status == 0 and sol.y.shape[1] == len(u)
        xs = sol.y[0] * MM_PER_M if ok else np.full(len(u), np.nan)
    else:
        xs = np.empty(len(u))
        y = y0
        sample = 0
        for i, w in enumerate(weights):
            ode.weights = w
            sol = solve_ivp(ode.rhs, (edges[i], edges[i + 1]), y, method=method, rtol=rtol, atol=atol)
            if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
                ok = False
                break
            y = list(sol.y[:, -1])
            if abs(edges[i + 1] - t_samples[sample]) < 1e-12:
                xs[sample] = y[0] * MM_PER_M
                sample += 1
    return time.perf_counter() - t0, xs, ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per fixed-step run")
    parser.add_argument("--ivp-seconds", type=float, default=2.0, help="simulated seconds per solve_ivp run")
    args = parser.parse_args(argv)
    params = held_at_rest(PhysicalParams())
    ts = params.integrator.sample_time_s
    n = round(args.seconds / ts)
    n_ivp = round(args.ivp_seconds / ts)

    u_free = free_input(params, n)
    wall_free, x_free = run_fixed(params, u_free)
    clamped = dataclasses.replace(params, initial=dataclasses.replace(params.initial, clamped=True))
    wall_clamped, _ = run_fixed(clamped, clamped_input(n))
    wall_stops, _ = run_fixed(params, stops_input(n))
    rt = {
        "free": args.seconds / wall_free,
        "clamped": args.seconds / wall_clamped,
        "stops": args.seconds / wall_stops,
    }
    print(
        f"fixed step {params.integrator.max_step_s * 1e3:g} ms, switched valves, "
        f"{args.seconds:g} s simulated:"
    )
    for name, value in rt.items():
        print(f"  {name:8s} {value:8.1f} x real time")

    ref_params = dataclasses.replace(
        params,
        integrator=dataclasses.replace(
            params.integrator, max_step_s=params.integrator.max_step_s / REFERENCE_STEP_DIVISOR
        ),
    )
    plant_ref = PhysicalPlant(ref_params)
    x_ref = np.empty(n)
    for k, duty in enumerate(u_free):
        plant_ref.step(duty)
        x_ref[k] = plant_ref.position_mm
    err_full = float(np.max(np.abs(x_free - x_ref)))
    print(f"free run stays within {x_ref.min():.1f}..{x_ref.max():.1f} mm (off the stops)")
    err_ivp_window = float(np.max(np.abs(x_free[:n_ivp] - x_ref[:n_ivp])))
    print(
        f"max |x - x_ref| against a {ref_params.integrator.max_step_s * 1e6:g} us step: {err_full:.4f} mm "
        f"over {args.seconds:g} s ({err_ivp_window:.4f} mm over the first {args.ivp_seconds:g} s)"
    )

    results: list[dict[str, Any]] = []
    u_ivp = u_free[:n_ivp]
    for method in ("LSODA", "RK45"):
        for single in (False, True):
            chosen: dict[str, Any] | None = None
            for rtol in RTOL_LADDER:
                wall, xs, ok = run_ivp(params, u_ivp, method, rtol, single)
                err = float(np.max(np.abs(xs - x_ref[:n_ivp]))) if ok else float("inf")
                chosen = {
                    "method": method,
                    "calls": "single" if single else "per_segment",
                    "rtol": rtol,
                    "realtime_factor": args.ivp_seconds / wall,
                    "max_position_error_mm": err,
                    "as_accurate": err <= err_ivp_window,
                }
                if chosen["as_accurate"]:
                    break
            assert chosen is not None
            if chosen["as_accurate"]:  # the median of REPEATS runs at the chosen tolerance
                rtol = chosen["rtol"]
                walls = [run_ivp(params, u_ivp, method, rtol, single)[0] for _ in range(REPEATS - 1)]
                walls.append(args.ivp_seconds / chosen["realtime_factor"])
                chosen["realtime_factor"] = args.ivp_seconds / float(np.median(walls))
            results.append(chosen)
            print(
                f"  solve_ivp {method:5s} {chosen['calls']:11s} rtol {chosen['rtol']:.0e}: "
                f"{chosen['realtime_factor']:7.1f} x real time, "
                f"error {chosen['max_position_error_mm']:.4f} mm"
                f"{'' if chosen['as_accurate'] else ' (NOT as accurate: tightest tolerance tried)'}"
            )
    accurate = [r for r in results if r["as_accurate"]] or results
    best = max(accurate, key=lambda r: r["realtime_factor"])
    speedup = rt["free"] / best["realtime_factor"]
    print(
        f"fixed step {rt['free']:.1f} x real time vs best solve_ivp ({best['method']}, {best['calls']}) "
        f"{best['realtime_factor']:.1f} x, same run: {speedup:.1f}x faster"
    )
    print(
        json.dumps(
            {
                "realtime_factor": rt["free"],
                "realtime_factor_clamped": rt["clamped"],
                "realtime_factor_stops": rt["stops"],
                "solve_ivp_best_realtime_factor": best["realtime_factor"],
                "solve_ivp_best": f"{best['method']} {best['calls']} rtol={best['rtol']:g}",
                "speedup_vs_solve_ivp": speedup,
                "max_position_error_mm": err_full,
                "reference_step_s": ref_params.integrator.max_step_s,
                "solve_ivp": results,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
