"""Report rendering on synthetic run databases: the paper's tables beside ours, summary.json, figures,
and fidelity verdicts that can fail."""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
from pathlib import Path

import numpy as np
import pytest
from campaign_synthetic import (
    SAG_HOLD_S,
    SYNTHETIC_CAMPAIGN,
    mass_run,
    position_step_run,
    results_folder,
    sag_mm,
)
from helpers.processes import ENV, bench_argv

from bench.campaign.loader import load_campaign
from bench.experiments.kinds import KINDS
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
        kinds=KINDS,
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
    verdicts = {c["key"]: c["passed"] for c in s["fidelity"]}
    assert verdicts["table1.simulation.rise_s.python_control"]
    assert verdicts["table1.simulation.settling_s.python_control"]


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
    verdicts = {c["key"]: c["passed"] for c in s["fidelity"]}
    assert verdicts["table3.0.5"] and verdicts["table3.1"]
    assert not verdicts["table3.2"]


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


def test_every_table_carries_verdicts_and_the_html_colours_them(report: tuple[Path, dict]) -> None:
    out, _ = report
    html = (out / "report.html").read_text()
    tables = html.split("<table>")[1:]
    assert len(tables) >= 5  # scorecard, Table 1, Table 1's (missing) sweep is a paragraph, Table 3, runs
    for table in tables:
        body = table.split("</table>")[0]
        assert "class='pass'" in body or "class='miss'" in body, body[:200]
    md = (out / "report.md").read_text()
    for block in md.split("\n\n"):
        if block.startswith("| "):
            cells = {c.strip().split(" ")[0].rstrip(":") for c in block.replace("\n", "|").split("|")}
            assert cells & {"pass", "MISS", "FAIL", "ok"}, block[:200]


def test_figures_sit_beside_their_tables_under_a_contents_list(report: tuple[Path, dict]) -> None:
    out, _ = report
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    contents = md[md.index("**Contents**") : md.index("## Scorecard")]
    for heading in ("Table 1: position control", "Table 3 and Figure 18: compliance with mass", "Runs"):
        anchor = heading.lower().replace(":", "").replace(" ", "-")
        assert f"[{heading}](#{anchor})" in contents
        assert f"id='{anchor}'" in html
    sections = {part.split("\n", 1)[0]: part for part in md.split("\n## ")[1:]}
    assert "figures/fig_position_step.png" in sections["Table 1: position control"]
    assert "figures/fig18_deflection.png" in sections["Table 3 and Figure 18: compliance with mass"]
    assert md.index("## Scorecard") < md.index("## Table 1") < md.index("## Conventions")


BAD_DATABASES = {
    "experiment/position_sweep[step_mm=-20]/r1": "corrupt",
    "experiment/position_sweep[step_mm=50]/r1": "empty",
    "experiment/position_sweep[step_mm=-50]/r1": "foreign",
}


def _spoil(path: Path, how: str) -> None:
    for suffix in ("-wal", "-shm"):
        path.with_name(path.name + suffix).unlink(missing_ok=True)
    if how == "corrupt":
        path.write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 8)
    elif how == "empty":
        path.write_bytes(b"")
    else:
        path.unlink()
        with sqlite3.connect(path) as conn:
            conn.execute("CREATE TABLE recipes (name TEXT)")


def _campaign_report(results: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        bench_argv("campaign", "report", str(results)),
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=results.parent,
    )


def test_campaign_report_builds_from_the_good_runs_and_names_the_bad_ones(tmp_path: Path) -> None:
    """A corrupt, an empty and a foreign database, and an unreadable earlier attempt kept by resume: the
    command builds the report from the good runs, names every bad file on stderr, in the report and in
    summary.json, and still counts every figure of the paper campaign."""
    results = results_folder(tmp_path, SYNTHETIC_CAMPAIGN)
    spec = load_campaign(results.campaign_copy)
    runs = {r.key: r for r in spec.runs()}
    for key, how in BAD_DATABASES.items():
        _spoil(results.db_path(runs[key]), how)
    kept = results.db_path(runs["experiment/position_step/r1"]).with_name("position_step.r1.interrupted-1.db")
    _spoil(kept, "corrupt")
    done = _campaign_report(results.root)
    assert done.returncode == 0, done.stderr
    summary = json.loads((results.root / "summary.json").read_text())
    named = {Path(u["db"]).name for u in summary["unreadable"]}
    spoiled = {results.db_path(runs[k]).name for k in BAD_DATABASES} | {kept.name}
    assert named == spoiled
    md = (results.root / "report.md").read_text()
    assert "## Databases that could not be read" in md
    for name in spoiled:
        assert name in done.stderr and name in md
    assert [s["label"] for s in summary["table1_sweep"]["experiment"]["steps"]] == ["step_mm=20"]
    assert summary["table1"]["experiment"]["repeats"] == 1  # the good attempt beside the bad one is read
    assert len(summary["fidelity"]) == 46
    assert summary["totals"]["read"] == len(runs) - len(BAD_DATABASES)


def test_a_run_at_the_end_stop_is_said_on_stdout_and_fails_its_row(tmp_path: Path) -> None:
    """The table's step dipping to 0 mm: stdout says so and the report's stroke row fails, coloured; a
    sweep step that never settles reads never on stdout as in the report. The same folder without the dip
    says neither."""
    stop = results_folder(
        tmp_path / "stop",
        SYNTHETIC_CAMPAIGN,
        **{
            "experiment/position_step/r1": {"dip_to_mm": 0.0},
            "experiment/position_sweep[step_mm=20]/r1": {"stall": True},
            "experiment/position_sweep[step_mm=50]/r1": {"stall": True},
        },
    )
    done = _campaign_report(stop.root)
    assert done.returncode == 0, done.stderr
    fail = [line for line in done.stdout.splitlines() if "FAIL" in line]
    assert any("the table's step: reached the end stop at 0 mm" in line for line in fail), done.stdout
    md = (stop.root / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| End stops and soft limits |"))
    assert "FAIL: end stop at 0 mm" in row and "| MISS |" in row
    html = (stop.root / "report.html").read_text()
    assert "<td class='miss'>MISS</td>" in html.split("End stops and soft limits")[1].split("</tr>")[0]
    sweep = done.stdout[done.stdout.index("Table 1 sweep") :].splitlines()
    settling = next(line for line in sweep if line.strip().startswith("settling s"))
    assert settling.split()[2] == "never" and "n/a" not in settling  # the extending median never settles
    assert "| median, extending |" in md and "never" in md.split("| median, extending |")[1].split("\n")[0]

    clean = results_folder(tmp_path / "clean", SYNTHETIC_CAMPAIGN)
    done = _campaign_report(clean.root)
    assert done.returncode == 0, done.stderr
    assert "end stop" not in done.stdout
    summary = json.loads((clean.root / "summary.json").read_text())
    stroke = next(c for c in summary["fidelity"] if c["key"] == "table1.step.stroke")
    assert stroke["passed"] and stroke["value"] == 0
