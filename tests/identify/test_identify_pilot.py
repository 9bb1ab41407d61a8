"""The pilot run of ``identify --model position``: the balanced duty's retract ratio measured from
the rod's full-speed extend and retract rates and reversal lags, on synthetic telemetry, on the emulator's
default plant (the calibration's 1.227) and on a plant file with another rod diameter."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from bench.cli import identify_cmd
from bench.experiments.executor import PlanExecutor
from bench.experiments.hands import EmulatorHands
from bench.identify.arx import velocity_gain
from bench.identify.paper import paper_model
from bench.identify.pilot_rates import PilotError, check_inside_stroke, half_period_rates, pilot_rates
from bench.workflows.identification import IDENT_PILOT_STOP_MARGIN_MM, IdentifyOptions, run_pilot
from bench.workflows.model_files import load_model
from bench.workflows.session import EmulatorOptions, SessionOptions, open_session
from emulator.plant.presets import PREVIOUS_DEFAULT, preset_path

PRESET_FILE = preset_path(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about the
identification workflow, not about how close the default plant comes to the paper, which docs/plant.md
and the campaign's report measure."""

pytestmark = pytest.mark.timeout(240)

TS = 0.01
CALIBRATED_RATIO = 1.227
"""The default plant's zero-drift ratio from scripts/calibrate_plant.py (docs/plant.md)."""


def rod(
    halves: list[tuple[int, int]], v_e: float, v_r: float, lag_e: float, lag_r: float, ts: float = TS
) -> tuple:
    """A rod whose velocity follows the commanded full speed (+v_e or -v_r) with a first-order lag (lag_e
    extending, lag_r retracting), driven by +-255 half periods of the given (sign, samples of ts s);
    (pwm, y_mm)."""
    pwm = np.concatenate([np.full(n, 255.0 * sign) for sign, n in halves])
    y, v, pos = np.empty(pwm.size), 0.0, 100.0
    for k, u in enumerate(pwm):
        target, tau = (v_e, lag_e) if u > 0 else (-v_r, lag_r)
        v += (target - v) * ts / tau
        pos += v * ts
        y[k] = pos
    return pwm, y


def measure(pwm: np.ndarray, y: np.ndarray, extend_time_s: float = 0.35):
    halves = half_period_rates(y, pwm, TS, steady_fraction=0.5, min_samples=5)
    return pilot_rates(
        halves, extend_time_s=extend_time_s, min_rate_mm_s=5.0, ratio_range=(0.5, 2.0), min_halves=2
    )


@pytest.mark.parametrize(
    ("v_e", "v_r", "lag_e", "lag_r"), [(166.0, 142.0, 0.015, 0.03), (120.0, 150.0, 0.025, 0.01)]
)
def test_pilot_ratio_balances_a_synthetic_rod(v_e: float, v_r: float, lag_e: float, lag_r: float) -> None:
    pwm, y = rod([(1, 30), (-1, 30)] * 3, v_e, v_r, lag_e, lag_r)
    rates = measure(pwm, y)
    assert rates.extend_mm_s == pytest.approx(v_e, rel=0.01)
    assert rates.retract_mm_s == pytest.approx(v_r, rel=0.01)
    # the ratio drives the rod back where it started at T_e = 0.35 s; the rate ratio alone would drift
    # (simulated at 1 ms so that the retract time is not rounded to a 10 ms tick)
    fine, t_e = 0.001, 350
    drift = {}
    for name, ratio in (("pilot", rates.retract_ratio), ("rates", v_e / v_r)):
        _, y_b = rod([(1, t_e), (-1, round(ratio * t_e))] * 8, v_e, v_r, lag_e, lag_r, fine)
        drift[name] = abs(y_b[-1] - y_b[round((1 + ratio) * t_e) - 1]) / 7  # mm per period after the first
    assert drift["pilot"] < 0.1
    assert drift["rates"] > 1.0


def test_pilot_refuses_no_motion_a_stop_and_too_few_halves_and_clamps() -> None:
    pwm = np.tile(np.r_[np.full(30, 255.0), np.full(30, -255.0)], 3)
    with pytest.raises(PilotError, match="extends at 0 mm/s"):
        measure(pwm, np.full(pwm.size, 100.0) + 0.0)
    with pytest.raises(PilotError, match="1 extend half period"):
        measure(pwm[:90], rod([(1, 30), (-1, 30), (1, 30)], 166.0, 142.0, 0.02, 0.04)[1])
    # the soft limits, not the stroke, bound the pilot: the 194.95 mm a lunging pilot reached on the default
    # plant once passed a 5 mm margin to the 200 mm stroke, and the board tripped SOFT_LIMIT at 198 mm
    soft_limits = (2.0, 198.0)
    for reached in ((100.0, 194.95), (100.0, 180.0), (21.0, 100.0)):
        with pytest.raises(PilotError, match=r"within 20 mm of the soft limits 2\.\.198 mm"):
            check_inside_stroke(np.linspace(*reached, 50), soft_limits, IDENT_PILOT_STOP_MARGIN_MM)
    check_inside_stroke(np.linspace(23.0, 177.0, 50), soft_limits, IDENT_PILOT_STOP_MARGIN_MM)
    pwm, y = rod([(1, 30), (-1, 30)] * 3, 400.0, 100.0, 0.02, 0.02)  # a 4:1 rod: outside the sane range
    rates = measure(pwm, y)
    assert rates.measured_ratio > 2.0
    assert rates.retract_ratio == 2.0 and rates.clamped


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    identify_cmd.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_pilot_on_the_default_plant_measures_the_calibrated_ratio(tmp_path: Path, capsys) -> None:
    argv = ["identify", "--model", "position", "--plant", "nonlinear", "--plant-params", str(PRESET_FILE)]
    argv += ["--json", "--out", str(tmp_path)]
    assert run_cli(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    model = load_model(tmp_path / "model.json")
    pilot = model.extra["pilot"]
    assert model.extra["retract_ratio"] == pytest.approx(CALIBRATED_RATIO, rel=0.03)
    assert summary["retract_ratio"] == model.extra["retract_ratio"]
    assert model.extra["retract_ratio_source"].endswith("#run1/board0x10") and pilot["run"].endswith(
        "run1/board0x10"
    )
    assert pilot["extend_mm_s"] > pilot["retract_mm_s"] > 0.0
    assert [s.rsplit("#", 1)[1] for s in model.extra["sources"]] == ["run2/board0x10", "run3/board0x10"]
    assert model.fit_pct >= 90.0 and model.extra["stable"]
    assert velocity_gain(model.arx()) == pytest.approx(velocity_gain(paper_model("position")), rel=0.10)
    assert "measured by the pilot run" in (tmp_path / "report.md").read_text()


def test_retract_ratio_option_skips_the_pilot(tmp_path: Path) -> None:
    argv = [
        "identify",
        "--model",
        "position",
        "--plant",
        "linear",
        "--duration-s",
        "5",
        "--retract-ratio",
        "1.1",
    ]
    assert run_cli([*argv, "--out", str(tmp_path)]) == 0
    model = load_model(tmp_path / "model.json")
    assert model.extra["retract_ratio"] == 1.1 and model.extra["retract_ratio_source"] == "--retract-ratio"
    assert "pilot" not in model.extra
    assert [s.rsplit("#", 1)[1] for s in model.extra["sources"]] == ["run1/board0x10", "run2/board0x10"]
    with pytest.raises(SystemExit):
        run_cli([*argv[:-1], "7", "--out", str(tmp_path / "x")])


async def pilot_on(tmp_path: Path, rod_mm: float | None) -> dict:
    plant_file = PRESET_FILE
    if rod_mm is not None:
        plant_file = tmp_path / "plant.toml"
        text = PRESET_FILE.read_text().replace("rod_mm = 6.0", f"rod_mm = {rod_mm}")
        assert text != PRESET_FILE.read_text()
        plant_file.write_text(text)
    session = SessionOptions(
        emulator=EmulatorOptions(plant="nonlinear", speed="max", plant_params=plant_file)
    )
    options = IdentifyOptions(model="position", excitation="board", session=session)
    async with open_session(options.session) as opened:
        client = opened.client
        executor = PlanExecutor(client, options.board, EmulatorHands(client, options.board))
        balance = await run_pilot(options, executor, tmp_path / f"pilot-{rod_mm}.db")
    assert balance.pilot is not None and balance.pilot["retract_ratio"] == balance.retract_ratio
    return dict(balance.pilot)


async def test_pilot_ratio_follows_the_rod_diameter_of_a_plant_file(tmp_path: Path) -> None:
    default = await pilot_on(tmp_path, None)
    thick = await pilot_on(tmp_path, 8.0)
    # a thicker rod leaves less rod-side area: the retraction changes, the extension barely
    assert thick["extend_mm_s"] == pytest.approx(default["extend_mm_s"], rel=0.05)
    assert abs(thick["retract_mm_s"] / default["retract_mm_s"] - 1.0) > 0.05
    assert abs(thick["retract_ratio"] / default["retract_ratio"] - 1.0) > 0.05
    assert np.sign(thick["retract_ratio"] - default["retract_ratio"]) == np.sign(
        thick["rate_ratio"] - default["rate_ratio"]
    )
