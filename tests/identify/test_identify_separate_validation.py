"""The paper's procedure on the bench: position at +-255 with balanced duty from the board's own
square-wave generator, validation on a SEPARATE excitation recorded in the same command, and selection among
stable structures only."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from bench.cli import identify_cmd
from bench.experiments.ident_plans import balanced_half_periods, balanced_square_plan
from bench.identify.arx import ArxModel, velocity_gain
from bench.identify.options import Criterion
from bench.identify.paper import paper_model
from bench.identify.pipeline import identify
from bench.identify.selection import StructureResult, picks, select
from bench.identify.structures import Structure, parse_structures
from bench.workflows.loaders import load_run
from bench.workflows.model_files import load_model
from emulator.plant.presets import PREVIOUS_DEFAULT, preset_path
from protocol.constants import Mode

PRESET_FILE = preset_path(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about the
identification workflow, not about how close the default plant comes to the paper, which docs/plant.md
and the campaign's report measure."""

pytestmark = pytest.mark.timeout(240)


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    identify_cmd.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def position_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("ident-position-nonlinear")
    argv = ["identify", "--model", "position", "--plant", "nonlinear", "--plant-params", str(PRESET_FILE)]
    assert run_cli([*argv, "--out", str(out)]) == 0
    return out


def _records(out):
    return [
        load_run(out / "ident.db", output="position_mm", run_id=run, mode=int(Mode.EXCITATION))
        for run in (2, 3)  # run 1 is the pilot
    ]


def test_validation_run_is_a_different_excitation_than_the_estimation_run(position_dir) -> None:
    estimation, validation = _records(position_dir)
    u_est = np.concatenate([s.u for s in estimation.segments])
    u_val = np.concatenate([s.u for s in validation.segments])
    # both the paper's +-255 square wave ...
    assert set(np.unique(u_est)) == set(np.unique(u_val)) == {-255.0, 255.0}
    # ... with different half periods: the switching instants of the two runs differ
    n = min(u_est.size, u_val.size)
    assert np.mean(u_est[:n] != u_val[:n]) > 0.2
    switches_est = np.flatnonzero(np.diff(estimation.segments[0].u))
    switches_val = np.flatnonzero(np.diff(validation.segments[0].u))
    assert not np.array_equal(switches_est[:4], switches_val[:4])
    model = load_model(position_dir / "model.json")
    assert model.extra["validation"] == "separate run"
    assert model.extra["sources"][1].endswith("#run3/board0x10")


def test_the_records_are_the_boards_generator_tick_exactly_with_the_period_varying_per_burst(
    position_dir,
) -> None:
    """Every kept segment is whole periods of SQUARE_HIGH_TICKS ticks at +255 then the rest of
    SQUARE_PERIOD at -255, starting high at the mode entry: the board timed every switching instant."""
    periods = set()
    ratio = load_model(position_dir / "model.json").extra["retract_ratio"]  # the pilot's
    assert ratio == pytest.approx(1.227, rel=0.03)
    for record in _records(position_dir):
        for segment in record.segments:
            u = segment.u
            switches = np.flatnonzero(np.diff(u)) + 1
            runs = np.diff(np.concatenate(([0], switches, [u.size])))
            high, low = int(runs[0]), int(runs[1])
            assert u[0] == 255.0 and runs.size % 2 == 0
            assert np.array_equal(u, np.tile(np.repeat([255.0, -255.0], [high, low]), runs.size // 2))
            assert low / high == pytest.approx(ratio, abs=1.5 / high)  # the balanced duty, to a tick
            periods.add(high + low)
    assert len(periods) >= 6  # twelve bursts over the two runs, the period drawn per burst


def test_the_fit_is_computed_on_the_validation_run_and_the_model_ignores_it(position_dir) -> None:
    estimation, validation = _records(position_dir)
    grid = parse_structures("2-3-1,3-3-1")
    other = identify(estimation, grid, detrend="bias", estimation_fraction=0.5, validation=estimation)
    ours = identify(estimation, grid, detrend="bias", estimation_fraction=0.5, validation=validation)
    # the same estimation data gives the same model whatever validates it; only the fit changes
    assert np.array_equal(ours.chosen.model.a, other.chosen.model.a)
    assert ours.chosen.fit_pct != other.chosen.fit_pct
    assert ours.validation.n_samples == validation.n_samples


def test_nonlinear_position_meets_the_papers_fit_and_eq6_velocity_gain(position_dir) -> None:
    model = load_model(position_dir / "model.json")
    assert model.extra["stable"]
    assert model.fit_pct >= 90.0
    gain, paper = velocity_gain(model.arx()), velocity_gain(paper_model("position"))
    assert gain == pytest.approx(paper, rel=0.10)


def test_on_the_bench_record_an_unstable_structure_is_listed_but_not_chosen(position_dir) -> None:
    estimation, validation = _records(position_dir)
    grid = parse_structures("2-2-1..3-3-1")
    for criterion in Criterion:
        result = identify(
            estimation,
            grid,
            detrend="bias",
            estimation_fraction=0.5,
            criterion=criterion,
            validation=validation,
        )
        unstable = [r for r in result.results if not r.stable]
        assert unstable, "this record has unstable structures in its grid (2-2-1, 3-2-1 at +-255)"
        assert result.chosen.stable


def _result(structure: str, a: list[float], fpe_value: float, fit: float) -> StructureResult:
    na, nb, nk = (int(v) for v in structure.split("-"))
    model = ArxModel(a=np.array(a), b=np.full(nb, 0.01), nk=nk, loss=fpe_value, n_samples=1000)
    return StructureResult(
        structure=Structure(na, nb, nk),
        model=model,
        loss_v=fpe_value,
        fpe=fpe_value,
        aic_paper=np.log(fpe_value),
        aic_normalized=np.log(fpe_value),
        fit_pct=fit,
        one_step_fit_pct=99.9,
        n_estimation=1000,
    )


def test_select_skips_an_unstable_structure_with_better_criteria() -> None:
    # 1 - 2.0005 z^-1 + 1.0005 z^-2 has a pole at 1.0005 (the +-255 bursts' 2-3-1 of the old procedure)
    unstable = _result("2-3-1", [-2.0005, 1.0005], 1e-5, 95.0)
    stable = _result("3-3-1", [-1.7, 0.75, -0.05], 2e-5, 93.0)
    assert not unstable.stable and stable.stable
    for criterion in Criterion:
        assert select([unstable, stable], criterion) is stable
    assert set(picks([unstable, stable]).values()) == {stable.structure}


def test_select_falls_back_to_the_best_unstable_structure_marked_as_such() -> None:
    worse = _result("2-2-1", [-2.001, 1.001], 3e-5, 80.0)
    better = _result("2-3-1", [-2.0005, 1.0005], 1e-5, 95.0)
    chosen = select([worse, better], Criterion.FPE)
    assert chosen is better and not chosen.stable


def test_balanced_plan_draws_other_half_periods_for_another_seed_and_balances_the_duty() -> None:
    kwargs = {"periods": 5, "half_period_s": (0.25, 0.45), "retract_ratio": 1.227}
    a, b = balanced_half_periods(seed=1, **kwargs), balanced_half_periods(seed=1001, **kwargs)
    assert a != b
    for n_ext, n_ret in a:
        assert 25 <= n_ext <= 45
        assert n_ret == pytest.approx(1.227 * n_ext, abs=1.0)
    plan = balanced_square_plan(
        start_mm=100.0,
        amplitude_pwm=255,
        half_period_s=(0.25, 0.45),
        retract_ratio=1.227,
        periods_per_burst=5,
        bursts=2,
        settle_s=2.0,
        seed=1,
    )
    duties = [s.values["PWM_OPEN_LOOP"] for s in plan.steps if "PWM_OPEN_LOOP" in getattr(s, "values", {})]
    assert set(duties) == {255, -255}
    assert len(duties) == 2 * (1 + 2 * 5)  # warm-up period, then two bursts of five periods
    # the warm-up period is before the record window
    first_burst = next(s for s in plan.steps if getattr(s, "label", "") == "burst 1 period 1")
    warm_up = next(s for s in plan.steps if getattr(s, "label", "") == "warm-up period 1")
    assert warm_up.tick < plan.record.tick <= first_burst.tick
    # with pressurising pulses every burst (the warm-up's too) opens with them, right before its first period
    pressurised = balanced_square_plan(
        start_mm=100.0,
        amplitude_pwm=255,
        half_period_s=(0.25, 0.45),
        retract_ratio=1.227,
        periods_per_burst=5,
        bursts=2,
        settle_s=2.0,
        seed=1,
        pressurise_periods=2,
        pressurise_half_s=0.08,
    )
    writes = [s for s in pressurised.steps if "PWM_OPEN_LOOP" in getattr(s, "values", {})]
    assert len(writes) == len(duties) + 3 * 4
    for label in ("warm-up period 1", "burst 1 period 1", "burst 2 period 1"):
        first = next(i for i, s in enumerate(writes) if s.label == label)
        pulses = writes[first - 4 : first]
        assert [(s.tick - writes[first].tick, s.values["PWM_OPEN_LOOP"]) for s in pulses] == [
            (-32, 255),
            (-24, -255),
            (-16, 255),
            (-8, -255),
        ]
        assert all("pressurising pulse" in s.label for s in pulses)


def test_balanced_plan_refuses_bad_parameters() -> None:
    with pytest.raises(ValueError, match="retract_ratio"):
        balanced_half_periods(seed=1, periods=3, half_period_s=(0.25, 0.45), retract_ratio=0.0)
    with pytest.raises(ValueError, match="half_period_s"):
        balanced_half_periods(seed=1, periods=3, half_period_s=(0.45, 0.25), retract_ratio=1.2)
