"""The pure parts of a sweep: sampling and seeds, the reduction of a run to metrics, the analysis, the
TOML writer."""

from __future__ import annotations

import itertools
import math
import tomllib

import numpy as np
import pytest
from sweep_helpers import REPO

from bench.sweep import analysis, reduce, sampling, tomlfile
from bench.sweep.sampling import Distribution
from bench.sweep.spec import Criterion

# --- sampling ----------------------------------------------------------------------------------------------


def test_a_latin_hypercube_puts_one_point_in_each_stratum_of_every_parameter() -> None:
    dists = [Distribution("uniform", low=10.0, high=20.0), Distribution("loguniform", low=1.0, high=100.0)]
    design = sampling.draw(dists, "lhs", 16, seed=4)
    assert design.unit is not None
    for j in range(2):
        strata = np.sort(np.floor(design.unit[:, j] * 16).astype(int))
        assert strata.tolist() == list(range(16))
    values = np.asarray(design.values)
    assert np.all((values[:, 0] >= 10.0) & (values[:, 0] <= 20.0))
    assert np.allclose(np.log(values[:, 1]), np.log(1.0) + design.unit[:, 1] * np.log(100.0))


def test_points_and_seeds_are_reproducible_and_seeds_come_from_seedsequence_spawn() -> None:
    dists = [Distribution("uniform", low=0.0, high=1.0)]
    for sampler in ("random", "lhs", "sobol"):
        a = sampling.draw(dists, sampler, 8, seed=9)
        assert a.values == sampling.draw(dists, sampler, 8, seed=9).values
        assert a.values != sampling.draw(dists, sampler, 8, seed=10).values
    _, tasks = np.random.SeedSequence(9).spawn(2)
    expected = [int(c.generate_state(1, dtype=np.uint32)[0]) for c in tasks.spawn(5)]
    assert list(sampling.task_seeds(9, 5)) == expected
    assert sampling.task_seeds(9, 3) == sampling.task_seeds(9, 5)[:3]  # task i's seed ignores the count


def test_a_sobol_design_of_a_power_of_two_is_balanced() -> None:
    design = sampling.draw([Distribution("uniform", low=0.0, high=1.0)] * 2, "sobol", 16, seed=1)
    assert design.unit is not None
    for j in range(2):
        assert np.bincount(np.floor(design.unit[:, j] * 4).astype(int), minlength=4).tolist() == [4, 4, 4, 4]


def test_a_grid_is_every_combination_of_the_parameters_values() -> None:
    dists = [
        Distribution("choice", values=(1.0, 2.0)),
        Distribution("integer", low=1, high=3),
        Distribution("uniform", low=0.0, high=1.0, levels=3),
    ]
    design = sampling.draw(dists, "grid", 0, seed=0)
    assert design.values == tuple(itertools.product((1.0, 2.0), (1, 2, 3), (0.0, 0.5, 1.0)))
    assert sampling.grid_size(dists) == 18 and design.unit is None


def test_distributions_map_the_unit_interval_to_their_values() -> None:
    u = np.linspace(0.0, 1.0, 101)
    ints = Distribution("integer", low=2, high=4).from_unit(u)
    assert set(ints) == {2, 3, 4} and all(isinstance(v, int) for v in ints)
    assert Distribution("choice", values=("paper", "offset_free")).from_unit(np.array([0.1, 0.9])) == (
        "paper",
        "offset_free",
    )
    normal = np.asarray(Distribution("normal", low=80.0, high=100.0, mean=90.0, std=5.0).from_unit(u))
    assert normal.min() == 80.0 and normal.max() == 100.0 and normal[50] == pytest.approx(90.0)
    assert np.all(np.diff(normal) >= 0)


# --- reduction ---------------------------------------------------------------------------------------------


def test_a_runs_metrics_take_the_worst_step_and_name_nested_figures() -> None:
    summary = {
        "status": "completed",
        "samples": 3,
        "steps": [
            {
                "rise_s": 0.2,
                "settling_s": 0.5,
                "overshoot_pct": 3.0,
                "ess_pct": 0.02,
                "rms_error": 4.0,
                "initial": 1,
            },
            {"rise_s": 0.3, "settling_s": math.nan, "overshoot_pct": 1.0, "ess_pct": 0.05, "rms_error": 2.0},
        ],
        "rms_error": 3.5,
        "deflection": {"peak_mm": 30.0, "at_delay_mm": {"0.5": 20.0}},
        "position_range_mm": [10.0, 120.0],
        "note": "text is not a metric",
    }
    out = reduce.flatten(summary, "run[ks_n_per_mm=2]")
    assert out == {
        "run[ks_n_per_mm=2].rise_s": 0.3,
        "run[ks_n_per_mm=2].settling_s": pytest.approx(math.nan, nan_ok=True),
        "run[ks_n_per_mm=2].overshoot_pct": 3.0,
        "run[ks_n_per_mm=2].ess_pct": 0.05,
        "run[ks_n_per_mm=2].rms_error": 4.0,
        "run[ks_n_per_mm=2].record_rms_error": 3.5,
        "run[ks_n_per_mm=2].deflection.peak_mm": 30.0,
        "run[ks_n_per_mm=2].deflection.at_delay_mm[0.5]": 20.0,
        "run[ks_n_per_mm=2].position_range_mm[0]": 10.0,
        "run[ks_n_per_mm=2].position_range_mm[1]": 120.0,
    }


def test_control_effort_is_the_pwm_rms_and_its_travel_per_second() -> None:
    t = np.arange(4) * 0.01
    e = reduce.effort(t, [0.0, 100.0, -100.0, 0.0])
    assert e["effort_pwm_rms"] == pytest.approx(math.sqrt(20000.0 / 4))
    assert e["pwm_travel_per_s"] == pytest.approx(400.0 / 0.04)


def test_criteria_fail_on_a_missing_or_nan_metric() -> None:
    criteria = (Criterion("a.settling_s", None, 1.5), Criterion("a.ess_pct", 0.0, 0.1))
    assert reduce.evaluate(criteria, {"a.settling_s": 1.0, "a.ess_pct": 0.05}) == (True, ())
    assert reduce.evaluate(criteria, {"a.settling_s": math.nan, "a.ess_pct": 0.5}) == (
        False,
        ("a.settling_s <= 1.5", "0 <= a.ess_pct <= 0.1"),
    )
    assert reduce.evaluate(criteria, {"a.ess_pct": 0.05}) == (False, ("a.settling_s <= 1.5",))


def test_a_run_whose_board_faulted_does_not_pass() -> None:
    ok = {"a.settling_s": 1.0}
    criterion = (Criterion("a.settling_s", None, 1.5),)
    assert reduce.evaluate(criterion, ok, {"a": 0, "b": 0}) == (True, ())
    assert reduce.evaluate(criterion, ok, {"a": 0x02 | 0x08}) == (
        False,
        ("a: no fault (got SOFT_LIMIT|SENSOR)",),
    )
    assert reduce.run_metrics("a", {}, [0.0, 0.01], [0.0, 0.0], fault_bits=2)["a.fault_bits"] == 2.0


# --- analysis ----------------------------------------------------------------------------------------------


def test_the_pass_rate_has_wilsons_interval() -> None:
    r = analysis.pass_rate([True] * 8 + [False] * 2)
    assert (r.n, r.passed, r.rate) == (10, 8, 0.8)
    assert r.low == pytest.approx(0.4902, abs=1e-4) and r.high == pytest.approx(0.9433, abs=1e-4)
    assert analysis.pass_rate([True] * 5).high == 1.0


def test_pass_rates_by_value_and_by_quantile_bin() -> None:
    by_value = analysis.pass_rate_by([12.0, 16.0, 12.0, 20.0], [True, False, False, True])
    assert [(b.label, b.rate.n, b.rate.passed) for b in by_value] == [
        ("12", 2, 1),
        ("16", 1, 0),
        ("20", 1, 1),
    ]
    x = list(range(10))
    bins = analysis.pass_rate_by(x, [v < 5 for v in x], bins=2, max_values=4)
    assert [(b.rate.n, b.rate.passed) for b in bins] == [(5, 5), (5, 0)]


def test_the_pareto_front_is_the_set_no_task_dominates() -> None:
    rng = np.random.default_rng(3)
    y = rng.random((60, 3))
    y[5] = [np.nan, 0.0, 0.0]  # not finite: never on the front
    front = set(analysis.pareto_front(y).tolist())
    finite = [i for i in range(60) if np.all(np.isfinite(y[i]))]
    brute = {
        i for i in finite if not any(np.all(y[j] <= y[i]) and np.any(y[j] < y[i]) for j in finite if j != i)
    }
    assert front == brute and 5 not in front and front


def test_the_worst_cases_are_the_failures_then_the_largest_excess() -> None:
    completed = [True, True, False, True, True]
    settling = [1.0, 3.0, math.nan, math.nan, 1.6]
    sev = analysis.severity(completed, [settling], [(None, 1.5)])
    assert sev[0] == pytest.approx(-1 / 3) and sev[1] == pytest.approx(1.0) and math.isinf(sev[3])
    assert analysis.worst_cases(completed, sev, 4).tolist() == [2, 3, 1, 4]


# --- the TOML writer ---------------------------------------------------------------------------------------


def test_a_campaign_written_as_toml_reads_back_the_same() -> None:
    data = tomllib.loads((REPO / "bench" / "campaigns" / "paper.toml").read_text())
    data["columns"]["experiment"]["plant_params"] = {"friction": {"viscous_n_s_m": 1e-3}, "a b": [1, 2.5]}
    assert tomllib.loads(tomlfile.dumps(data, header=["a comment", ""])) == data
    with pytest.raises(ValueError):
        tomlfile.dumps({"x": math.nan})


# --- units and the reasons a task did not pass -------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "value", "shown"),
    [
        ("plant.air.supply_pa", 506400.0, "506.4 kPa"),  # a pressure in kPa, not 5.064e+05
        ("plant.air.supply_pa", 6.5e5, "650.0 kPa"),
        ("position_step.settling_s", math.nan, "never"),  # a step that never settled
        ("position_step.settling_s", math.inf, "never"),
        ("position_step.settling_s", 0.4321, "0.4321 s"),  # 4 significant digits
        ("position_step.settling_s", 1.23456, "1.235 s"),
        ("position_step.settling_s", 0.0000123, "0.000012 s"),  # at most 6 decimals, no exponent
        ("position_step.ess_pct", math.nan, "n/a"),  # no value of a metric that is not a time
        ("position_step.ess_pct", 0.25, "0.2500 %"),
        ("plant.friction.viscous_n_s_m", 52.25, "52.25 N s/m"),
        ("plant.mechanics.payload_kg", 3, "3 kg"),
        ("registers.PWM_DEADZONE", 12.0, "12 PWM"),  # a register by the register table, a whole count
        ("registers.PWM_DEADZONE", 12.5, "12.50 PWM"),
        ("plant.cylinder.bore_mm", 16.0, "16.00 mm"),
        ("position_step.pwm_travel_per_s", 73.77, "73.77 PWM/s"),  # not a time: _per_s before _s
        ("force_step.fault_bits", 123456.0, "123456"),  # no unit, never 1.235e+05
    ],
)
def test_a_value_is_written_in_its_engineering_unit_never_in_exponent_notation(
    name: str, value: float, shown: str
) -> None:
    from bench.sweep.units import fmt

    assert fmt(name, value) == shown
    assert "e+" not in shown and "e-" not in shown


def test_a_register_s_unit_comes_from_the_register_table() -> None:
    from bench.sweep.units import fmt, label
    from protocol.constants import DeviceKind
    from protocol.registers import find_by_name

    ks = find_by_name(DeviceKind.ACTUATOR, "KS")
    assert ks is not None and ks.unit
    assert label("registers.KS") == f"registers.KS ({ks.unit})"
    assert (
        fmt("registers.KS", 0.5).endswith(f" {ks.unit}")
        and fmt("registers.KS", 0.5, with_unit=False)[0] == "0"
    )


def test_a_task_that_did_not_pass_is_told_apart_by_its_cause() -> None:
    cause = analysis.failure_cause
    assert cause("completed", "", True, [], 2, calibrates=True) == analysis.CAUSE_PASSED
    missed = ["position_step.settling_s = 2.1 (required <= 1.5)"]
    assert cause("completed", "", False, missed, 2, calibrates=True) == analysis.CAUSE_CONTROLLER
    faulted = ["force_step.fault_bits: no fault (FAULT_ACTIVE SENSOR)"]
    assert cause("completed", "", False, faulted, 2, calibrates=False) == analysis.CAUSE_FAULT
    # the valve calibration's own exceptions, or any failure before the first run of a calibrating column
    calibration = "CalibrationError: the rod did not move at PWM 255"
    assert cause("failed", calibration, False, [], 0, calibrates=False) == analysis.CAUSE_CALIBRATION
    assert cause("failed", "RuntimeError: x", False, [], 0, calibrates=True) == analysis.CAUSE_CALIBRATION
    assert cause("failed", "RuntimeError: x", False, [], 1, calibrates=True) == analysis.CAUSE_OTHER
    assert cause("failed", "campaign refused: gains.position: unstable", False, [], 0, calibrates=True) == (
        analysis.CAUSE_REFUSED
    )
    assert cause("timeout", "timed out after 60 s", False, [], 1, calibrates=True) == analysis.CAUSE_TIMEOUT


def test_spearman_is_the_rank_correlation_over_the_finite_pairs() -> None:
    x = np.arange(10.0)
    assert analysis.spearman(x, x**3) == pytest.approx(1.0)  # monotone, not linear
    assert analysis.spearman(x, -np.exp(x)) == pytest.approx(-1.0)
    y = np.asarray([1.0, 2.0, np.nan, 4.0, 3.0, np.nan, 7.0, 6.0, 9.0, 8.0])
    keep = np.isfinite(y)
    # the textbook formula without ties, over the finite pairs only
    rx, ry = np.argsort(np.argsort(x[keep])), np.argsort(np.argsort(y[keep]))
    n = int(keep.sum())
    expected = 1 - 6 * float(np.sum((rx - ry) ** 2)) / (n * (n * n - 1))
    assert analysis.spearman(x, y) == pytest.approx(expected)
    assert math.isnan(analysis.spearman([1.0, 2.0], [3.0, 4.0]))  # too few pairs
    assert math.isnan(analysis.spearman(x, np.ones(10)))  # a constant says nothing


def test_the_parameters_are_ranked_by_how_far_they_move_a_criterion_s_miss_rate() -> None:
    rng = np.random.default_rng(3)
    supply = rng.uniform(5e5, 7e5, 60)
    friction = rng.uniform(2.0, 4.0, 60)
    bore = list(rng.choice([12.0, 16.0, 20.0], 60))
    settling = 2.0 - (supply - 5e5) / 1e5 + 0.05 * rng.standard_normal(60)  # only the supply matters
    missed = settling > 1.0
    ranked = analysis.influence(
        {"plant.friction.static_n": list(friction), "plant.air.supply_pa": list(supply), "bore": bore},
        missed,
        settling,
    )
    assert ranked[0].parameter == "plant.air.supply_pa"
    top = ranked[0]
    assert top.rho < -0.9  # settling shortens as the supply grows
    assert top.worst_bin.high <= 5.5e5 + 1e4 and top.worst_bin.rate.rate == 1.0  # missed at a low supply
    assert top.best_bin.low >= 6e5 and top.best_bin.rate.rate == 0.0  # never missed above 600 kPa
    assert top.spread == 1.0 and all(f.spread < 0.6 for f in ranked[1:])
    # the spread is the miss rate's range over the parameter's own pass-rate bins
    for f in ranked:
        values = {
            "plant.friction.static_n": list(friction),
            "plant.air.supply_pa": list(supply),
            "bore": bore,
        }
        rates = [b.rate.rate for b in analysis.pass_rate_by(values[f.parameter], missed)]
        assert f.spread == pytest.approx(max(rates) - min(rates))
