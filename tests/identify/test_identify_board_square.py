"""``identify --model position`` excitation plans: the board's square generator with SQUARE_HIGH_TICKS (the
default) and the host-scheduled fallback (``--excitation host``)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from bench.cli import identify_cmd
from bench.experiments.ident_plans import balanced_half_periods, board_square_plan, pressurise_ticks
from bench.experiments.plan import Write
from bench.identify.arx import velocity_gain
from bench.identify.paper import paper_model
from bench.workflows.identify_settings import IDENT_SQUARE_BURSTS
from bench.workflows.loaders import load_run
from bench.workflows.model_files import load_model
from emulator.plant.presets import PREVIOUS_DEFAULT, preset_path
from protocol.constants import ExcitationKind, Mode

PRESET_FILE = preset_path(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about the
identification workflow, not about how close the default plant comes to the paper, which docs/plant.md
and the campaign's report measure."""

pytestmark = pytest.mark.timeout(240)

PLAN = {
    "start_mm": 100.0,
    "amplitude_pwm": 255,
    "half_period_s": (0.25, 0.45),
    "retract_ratio": 1.227,
    "periods_per_burst": 5,
    "bursts": 4,
    "settle_s": 2.0,
    "pressurise_periods": 2,
    "pressurise_half_s": 0.08,
}


def _excitation_writes(plan) -> list[Write]:
    return [s for s in plan.steps if isinstance(s, Write) and s.values.get("MODE") == int(Mode.EXCITATION)]


def _open_loop_duties(plan, after: int, before: int) -> list[tuple[int, float]]:
    return [
        (s.tick, s.values["PWM_OPEN_LOOP"])
        for s in plan.steps
        if isinstance(s, Write) and "PWM_OPEN_LOOP" in s.values and after <= s.tick < before
    ]


def test_board_plan_writes_the_generator_once_per_burst_with_the_balanced_high_time() -> None:
    plan = board_square_plan(**PLAN, seed=1)
    writes = _excitation_writes(plan)
    assert len(writes) == 1 + 4  # warm-up, then the bursts
    halves = balanced_half_periods(seed=1, periods=5, half_period_s=(0.25, 0.45), retract_ratio=1.227)
    for write, (n_ext, n_ret) in zip(writes, halves, strict=True):
        v = write.values
        assert v["EXC_KIND"] == int(ExcitationKind.SQUARE)
        assert (v["SQUARE_AMPLITUDE"], v["SQUARE_OFFSET"]) == (255, 0)
        assert (v["SQUARE_PERIOD"], v["SQUARE_HIGH_TICKS"]) == (n_ext + n_ret, n_ext)
        assert 25 <= n_ext <= 45 and n_ret == pytest.approx(1.227 * n_ext, abs=1.0)
    # each burst lasts whole periods, then the rod is held at start_mm (position mode)
    for write in writes[1:]:
        after = next(s for s in plan.steps if isinstance(s, Write) and s.tick > write.tick)
        assert after.tick - write.tick == 5 * write.values["SQUARE_PERIOD"]
        assert after.values == {"POSITION_SETPOINT": 100.0, "MODE": int(Mode.POSITION)}
    assert len({w.values["SQUARE_PERIOD"] for w in writes[1:]}) > 1  # the period varies per burst
    # every burst, the warm-up's too, opens with its pressurising pulses in open-loop mode, right up to the
    # generator's first tick: two periods of 8 ticks out and 8 back, so that the generator's first
    # extension starts after a retraction, against a rod-side chamber at supply pressure
    previous_end = 0
    for write in writes:
        pulses = _open_loop_duties(plan, previous_end, write.tick)
        assert pulses == [(write.tick - 32 + 8 * k, 255 if k % 2 == 0 else -255) for k in range(4)]
        previous_end = write.tick + write.values["SQUARE_PERIOD"]
    # the warm-up is before the record window, the first burst's pulses inside it
    assert writes[0].tick < plan.record.tick <= writes[1].tick - 32
    assert plan.record.end >= writes[-1].tick + 5 * writes[-1].values["SQUARE_PERIOD"]
    other = board_square_plan(**PLAN, seed=1001)
    assert [w.values["SQUARE_PERIOD"] for w in _excitation_writes(other)] != [
        w.values["SQUARE_PERIOD"] for w in writes
    ]


def test_board_plan_refuses_bad_parameters() -> None:
    with pytest.raises(ValueError, match="bursts"):
        board_square_plan(**{**PLAN, "bursts": 0}, seed=1)
    with pytest.raises(ValueError, match="amplitude_pwm"):
        board_square_plan(**{**PLAN, "amplitude_pwm": 256}, seed=1)
    with pytest.raises(ValueError, match="retract_ratio"):
        board_square_plan(**{**PLAN, "retract_ratio": -1.0}, seed=1)
    with pytest.raises(ValueError, match="pressurise_periods"):
        board_square_plan(**{**PLAN, "pressurise_periods": -1}, seed=1)
    with pytest.raises(ValueError, match="pressurise_half_s"):
        board_square_plan(**{**PLAN, "pressurise_half_s": 0.001}, seed=1)


def test_host_scheduled_fallback_still_identifies_the_nonlinear_plant(tmp_path) -> None:
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    identify_cmd.register(parser.add_subparsers())
    argv = ["identify", "--model", "position", "--plant", "nonlinear", "--plant-params", str(PRESET_FILE)]
    argv += ["--excitation", "host"]
    args = parser.parse_args([*argv, "--duration-s", "15", "--out", str(tmp_path)])
    assert args.func(args) == 0
    # run 1 is the pilot (host-written too), run 2 the estimation; each burst's pressurising pulses are
    # open-loop samples too, and are left out of the fit: its segments open with a whole extension
    db, kept = tmp_path / "ident.db", int(Mode.OPEN_LOOP)
    pulses = pressurise_ticks(
        IDENT_SQUARE_BURSTS["pressurise_periods"], IDENT_SQUARE_BURSTS["pressurise_half_s"]
    )
    record = load_run(db, output="position_mm", run_id=2, mode=kept, skip_ticks=pulses)
    u = np.concatenate([s.u for s in record.segments])
    assert set(np.unique(u)) == {-255.0, 255.0}
    assert all(np.all(s.u[:25] == 255.0) for s in record.segments)
    with_pulses = load_run(db, output="position_mm", run_id=2, mode=kept)
    assert all(np.array_equal(s.u[:16], np.repeat([255.0, -255.0], 8)) for s in with_pulses.segments)
    high_runs = {int(n) for s in record.segments for n in np.diff(np.flatnonzero(np.diff(s.u)))[::2]}
    assert len(high_runs) > 4  # a new half period every period, not one per burst
    model = load_model(tmp_path / "model.json")
    assert model.extra["n_samples"] == record.n_samples  # the fit left the pulses out
    assert model.extra["stable"] and model.fit_pct >= 90.0
    assert model.extra["retract_ratio"] == pytest.approx(1.227, rel=0.03)
    assert velocity_gain(model.arx()) == pytest.approx(velocity_gain(paper_model("position")), rel=0.10)
