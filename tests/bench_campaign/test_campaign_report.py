"""Report rendering on synthetic run databases: the paper's tables beside ours, summary.json, figures,
and fidelity verdicts that can fail."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from campaign_synthetic import SAG_HOLD_S, mass_run, position_step_run, sag_mm

from bench.report.build import ReportInputs, build_report
from bench.report.paper_data import TABLE1_POSITION

G = 9.81
PNG = b"\x89PNG\r\n\x1a\n"
PEAKS_MM = {0.5: 60.0, 1.0: 26.5, 2.0: 19.0}
"""Synthetic Table 3 peaks against the paper's NI 58.23 / 29.01 / 16.80 mm: +3.0 % (passes the 10 %
target), -8.7 % (passes), +13.1 % (misses)."""


def inputs(dbs: list[Path]) -> ReportInputs:
    return ReportInputs(
        name="synthetic",
        description="synthetic runs",
        campaign_file="synthetic.toml",
        campaign_sha256="0" * 64,
        columns={"simulation": "linear", "experiment": "nonlinear"},
        db_paths=dbs,
        table1="position_step",
        table2=None,
        table3="compliance_mass",
        deflection_delays_s=(0.5, 1.0, 2.0),
        experiments={"position_step": "position_step", "compliance_mass": "compliance_mass"},
    )


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("report")
    dbs = [
        position_step_run(out / "sim.db", "simulation"),
        position_step_run(out / "exp.db", "experiment", stretch=1.3),
    ]
    for ks in (0.5, 1.0, 2.0):
        dbs.append(mass_run(out / f"mass{ks}.db", ks, PEAKS_MM[ks]))
    files = build_report(inputs(dbs), out)
    return out, json.loads(files.summary.read_text())


def test_summary_has_the_issues_layout(report: tuple[Path, dict]) -> None:
    _, s = report
    for column in ("simulation", "experiment"):
        assert {"rise_s", "settling_s", "ess_pct"} <= set(s["table1"][column])
    assert s["table2"] == {}
    assert [r["ks_n_per_mm"] for r in s["table3"]] == [0.5, 1.0, 2.0]
    for row in s["table3"]:
        assert {"ks_n_per_mm", "theory_mm", "peak_mm", "at_delay_mm", "paper_ni_mm"} <= set(row)
        assert row["theory_mm"] == pytest.approx(3.0 * G / row["ks_n_per_mm"])
    assert s["paper"]["table1"] == TABLE1_POSITION
    assert s["totals"]["runs"] == 5 and s["totals"]["completed"] == 5


def test_the_simulation_column_equals_its_python_control_reference(report: tuple[Path, dict]) -> None:
    """The simulated data is the reference response itself, so the 1 % checks pass exactly."""
    _, s = report
    sim = s["table1"]["simulation"]
    for f in ("rise_s", "settling_s", "ess_pct"):
        assert sim[f] == pytest.approx(sim["python_control"][f])
    verdicts = {c["name"]: c["passed"] for c in s["fidelity"]}
    assert verdicts["Table 1 simulation rise_s vs python-control"]
    assert verdicts["Table 1 simulation settling_s vs python-control"]


def test_a_slower_experiment_shows_in_its_figures(report: tuple[Path, dict]) -> None:
    _, s = report
    sim, exp = s["table1"]["simulation"], s["table1"]["experiment"]
    assert exp["rise_s"] == pytest.approx(1.3 * sim["rise_s"], abs=0.02)
    assert exp["settling_s"] > sim["settling_s"]


def test_table3_reads_the_peak_and_the_fixed_delays(report: tuple[Path, dict]) -> None:
    _, s = report
    for row in s["table3"]:
        ks = row["ks_n_per_mm"]
        peak = PEAKS_MM[ks]
        assert row["peak_mm"] == pytest.approx(peak, rel=1e-9)
        expected_2s = float(sag_mm(np.array([2.0]), ks, peak)[0])
        assert row["at_delay_mm"]["2"] == pytest.approx(expected_2s, rel=1e-6)
        # the fitted static deflection is an extra beside the readings: after its 0.5 s hold the sag decays
        # as peak exp(-(t - 0.5) kI / ks), so the fit recovers its amplitude with a residual from the hold
        assert row["fitted_static_mm"] == pytest.approx(peak * math.exp(SAG_HOLD_S * 0.1 / ks), rel=1e-9)
        assert row["fitted_static_residual_mm"] < 1e-6
    verdicts = {c["name"]: c["passed"] for c in s["fidelity"]}
    assert verdicts["Table 3 ks 0.5 N/mm peak deflection vs paper (NI)"]
    assert verdicts["Table 3 ks 1 N/mm peak deflection vs paper (NI)"]
    assert not verdicts["Table 3 ks 2 N/mm peak deflection vs paper (NI)"]


def test_report_files_hold_the_tables_and_the_figures(report: tuple[Path, dict]) -> None:
    out, _ = report
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for text in (md, html):
        assert "Table 1: position control" in text and "Table 3" in text
        assert "0.7900 s" in text  # the paper's simulated settling time beside ours
        assert "python-control reference" in text
        assert "control.step_info" in text  # the convention is stated
    assert "<table>" in html and md.count("| Settling time (T_S) |") == 1
    figures = sorted((out / "figures").glob("*.png"))
    assert {p.name for p in figures} == {"fig_position_step.png", "fig18_deflection.png"}
    for p in figures:
        assert p.read_bytes()[:8] == PNG
        assert f"figures/{p.name}" in md


def test_nan_metrics_become_null_in_json(report: tuple[Path, dict]) -> None:
    out, s = report
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    for run in s["runs"].values():
        for step in run.get("steps", []):
            assert all(v is None or math.isfinite(v) for v in step.values() if not isinstance(v, str))
