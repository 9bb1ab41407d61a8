"""The identify and design commands on a CSV record: files written, clear errors, exit codes."""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np
import pytest
from ident_data_gen import FORCE_A, FORCE_B, arx_record, prbs

from bench.cli import design_cmd, identify_cmd


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    sub = parser.add_subparsers()
    identify_cmd.register(sub)
    design_cmd.register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture
def force_csv(tmp_path):
    rng = np.random.default_rng(12)
    u = prbs(rng, 3000, 20.0, 5) + 60.0
    y = arx_record(FORCE_A, FORCE_B, u - 60.0, 2e-3, rng) + 96.0
    path = tmp_path / "rig.csv"
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["time_s", "pwm", "force_n"])
        writer.writerows([k * 0.01, u[k], y[k]] for k in range(u.size))
    return path


def test_identify_from_csv_then_design(force_csv, tmp_path, capsys) -> None:
    out = tmp_path / "ident"
    argv = ["identify", "--from-csv", str(force_csv), "--input", "pwm", "--output", "force_n", "--ts", "0.01"]
    # the means removed, as the paper's force model: its input operating point is the PRBS's offset
    assert run_cli([*argv, "--model", "force", "--detrend", "mean", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["structure"] == "3-3-1" and summary["fit_pct"] > 95
    model = json.loads((out / "model.json").read_text())
    assert model["output"] == "force_n" and model["u_offset"] == pytest.approx(60.0, abs=3.0)
    report = (out / "report.md").read_text()
    assert "paper eq (7)" in report and "one-step fit" in report
    assert (out / "pole_zero.png").stat().st_size > 0 and (out / "validation_compare.png").stat().st_size > 0

    assert (
        run_cli(
            [
                "design",
                str(out / "model.json"),
                "--psi",
                "0.92",
                "--observer-poles",
                "0.05,0.23,0.01",
                "--json",
            ]
        )
        == 0
    )
    design = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert design["bank"] == "force" and design["n"] == 2 and design["stable"]
    assert design["horizon_search_chosen"] == 2
    assert set(design["registers_raw"]) >= {"FORCE_A1", "FORCE_KC3", "FORCE_PC", "FORCE_KOB1", "FORCE_N"}
    assert (out / "design.md").exists() and (out / "design_step.png").exists()


def test_usage_errors_exit_2_with_a_message(force_csv, tmp_path, capsys) -> None:
    assert run_cli(["identify", "--from-csv", str(force_csv), "--input", "pwm", "--output", "force_n"]) == 2
    assert "--from-csv needs --ts" in capsys.readouterr().err
    argv = ["identify", "--from-csv", str(force_csv), "--input", "pwm", "--output", "nope", "--ts", "0.01"]
    assert run_cli(argv) == 2
    assert "no column 'nope'" in capsys.readouterr().err
    argv = [
        "identify",
        "--from-csv",
        str(force_csv),
        "--input",
        "pwm",
        "--output",
        "force_n",
        "--ts",
        "0.01",
        "--structures",
        "3-3",
    ]
    assert run_cli(argv) == 2
    assert "expected na-nb-nk" in capsys.readouterr().err


def test_design_refusals_say_why(force_csv, tmp_path, capsys) -> None:
    out = tmp_path / "ident"
    argv = ["identify", "--from-csv", str(force_csv), "--input", "pwm", "--output", "force_n", "--ts", "0.01"]
    assert run_cli([*argv, "--out", str(out)]) == 0
    capsys.readouterr()
    model = str(out / "model.json")
    assert (
        run_cli(["design", model, "--psi", "0.92", "--observer-poles", "0.05,0.23", "--bank", "force"]) == 2
    )
    assert "observer poles: 2 given, the model has 3 states" in capsys.readouterr().err
    aggressive = [
        "design",
        model,
        "--psi",
        "0.2",
        "--n",
        "1",
        "--observer-poles",
        "0.05,0.23,0.01",
        "--bank",
        "force",
        "--step",
        "100",
    ]
    assert run_cli(aggressive) == 2
    err = capsys.readouterr().err
    assert "design refused" in err and "first move" in err and "x the PWM limit 255" in err
    assert not (out / "design.json").exists()
