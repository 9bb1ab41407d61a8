"""End to end on the built-in emulator's linear plant (eq 6 and eq 7 exactly, quantised sensors): the board's
own excitation, telemetry into a run database, identification, design, download, and the position step
with the paper's gains beside the identified design's. The linear plant is the one whose truth is known."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from bench.cli import design_cmd, identify_cmd
from bench.identify.arx import dc_gain, poles, velocity_gain
from bench.identify.paper import paper_model
from bench.workflows.model_files import load_model
from protocol.registers import by_name, defaults

pytestmark = pytest.mark.timeout(240)


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    sub = parser.add_subparsers()
    identify_cmd.register(sub)
    design_cmd.register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def position_model_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("ident-position")
    argv = ["identify", "--model", "position", "--plant", "linear", "--duration-s", "15", "--out", str(out)]
    assert run_cli(argv) == 0
    return out


def test_linear_position_identification_recovers_eq6(position_model_dir) -> None:
    model = load_model(position_model_dir / "model.json")
    truth = paper_model("position")
    assert model.fit_pct >= 90.0
    # 15 s of bursts of 5 periods of (1 + 1.44) x 0.35 s on average (the nominal ratio sizes them): 4
    # bursts, one segment each, none across the holds between them nor holding a pressurising pulse; runs 1
    # and 2 are the pilot (eq 6's ratio, about 1, is 21 % from the 1.25 its first run is run at), the
    # validation the run after the estimation run of the same command
    assert model.extra["segments"] == 4
    assert model.extra["validation"] == "separate run"
    assert [s.rsplit("#", 1)[1] for s in model.extra["sources"]] == ["run3/board0x10", "run4/board0x10"]
    assert len(model.extra["pilot"]["runs"]) == 2
    assert velocity_gain(model.arx()) == pytest.approx(velocity_gain(truth), rel=0.02)
    identified, expected = poles(model.arx()), poles(truth)
    assert abs(identified[0] - expected[0]) < 0.005  # the near-integrator
    assert abs(identified[1] - expected[1]) < 0.05  # the 29 ms velocity lag
    assert "paper eq (6)" in (position_model_dir / "report.md").read_text()


def test_linear_force_identification_is_close_to_eq7(tmp_path) -> None:
    argv = ["identify", "--model", "force", "--plant", "linear", "--out", str(tmp_path)]
    assert run_cli(argv) == 0
    model = load_model(tmp_path / "model.json")
    truth = paper_model("force")
    # the force ADC quantises to 0.84 N (eq 40), coarse against the response to a 5-tick PRBS of 20 PWM
    assert model.fit_pct >= 85.0
    assert dc_gain(model.arx()) == pytest.approx(dc_gain(truth), rel=0.03)
    assert abs(poles(model.arx())[0] - poles(truth)[0]) < 0.01


def test_loop_closes_design_apply_and_step_beside_the_papers_gains(position_model_dir, capsys) -> None:
    argv = [
        "design",
        str(position_model_dir / "model.json"),
        "--psi",
        "0.95",
        "--n",
        "2",
        "--observer-poles",
        "0.05,0.04,0.001",
        "--apply",
        "--verify-step",
        "10",
        "--plant",
        "linear",
        "--json",
    ]
    assert run_cli(argv) == 0
    body = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert body["applied"] and body["verified"]
    # the gains written are the identified design's, not the table's defaults
    table = defaults(by_name("POSITION_PC").device)
    assert body["registers_raw"]["POSITION_PC"] != table[by_name("POSITION_PC").address]
    # the board had the paper's gains (the table's defaults) before the download
    paper, ours = body["verify_step"]["before"], body["verify_step"]["after"]
    assert paper["POSITION_PC"] == pytest.approx(23.367801) != ours["POSITION_PC"]
    # the paper's gains on eq 6: 0.43 s rise and 0.78 s settling for a step that does not saturate
    # (docs/paper.md, PFC law)
    assert paper["rise_s"] == pytest.approx(0.43, abs=0.02)
    assert paper["settling_s"] == pytest.approx(0.78, abs=0.03)
    # the identified design behaves like the paper's on the plant it was identified on
    assert ours["rise_s"] == pytest.approx(paper["rise_s"], rel=0.15)
    assert ours["settling_s"] == pytest.approx(paper["settling_s"], rel=0.15)
    assert ours["ess_pct"] < 1.0
    report = (position_model_dir / "design.md").read_text()
    assert "the gains it had beside the new ones" in report
    assert np.isfinite(body["first_move"]["pwm"])
