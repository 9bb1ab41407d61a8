"""The scorecard on synthetic runs: sweeps read as median and worst case, statements that can be false,
and verdicts that follow the samples."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from campaign_synthetic import compliance_run, sweep_step_run

from bench.report.build import ReportInputs, build_report
from bench.report.runs import load_runs
from bench.report.statements import approach_time_s, compliance_statements
from bench.report.sweeps import summarize_sweep, sweep_figure

PAPER_T1 = {"rise_s": 0.80, "settling_s": 1.12, "ess_pct": 0.03}


def test_a_sweeps_median_and_worst_case_come_from_every_step(tmp_path: Path) -> None:
    stretches = {20.0: 1.0, -20.0: 1.5, 50.0: 2.0, -50.0: 2.5}
    dbs = [sweep_step_run(tmp_path / f"s{k}.db", "experiment", k, stretch=v) for k, v in stretches.items()]
    dbs.append(sweep_step_run(tmp_path / "stall.db", "experiment", -80.0, stall=True))
    (summary,) = summarize_sweep(load_runs(dbs), "position_sweep", PAPER_T1).values()
    assert [s.label for s in summary.steps] == [f"step_mm={k:g}" for k in (*stretches, -80.0)]
    rises = [s.metrics.rise_s for s in summary.steps[:4]]
    # slowing a step in time slows its rise by the same factor
    assert rises[1] == pytest.approx(1.5 * rises[0], abs=0.02)
    rise = summary.figures["rise_s"]
    # the stalled step never rises: it counts as never, moves the median and is the worst case
    assert rise.worst == math.inf and rise.worst_step == "step_mm=-80"
    assert rise.median == pytest.approx(sorted(rises)[2], abs=1e-9)
    assert summary.steps[4].metrics is not None and math.isnan(summary.steps[4].metrics.rise_s)


def test_the_worst_timing_is_the_one_furthest_from_the_paper_either_way() -> None:
    fig = sweep_figure("rise_s", ["a", "b", "c"], [0.05, 0.9, 1.3], paper=0.80)
    assert fig.worst_step == "a"  # 94 % too fast misses by more than 62 % too slow
    fig = sweep_figure("ess_pct", ["a", "b"], [0.5, 0.01], paper=0.03)
    assert fig.worst_step == "a"  # an error's worst is its largest


def _compliance(tmp_path: Path, exp_tau: float, force_n: float) -> list:
    tmp_path.mkdir()
    return load_runs(
        [
            compliance_run(tmp_path / "sim.db", "simulation", 0.5, tau_s=1.0, force_n=10.0),
            compliance_run(tmp_path / "exp05.db", "experiment", 0.5, tau_s=exp_tau, force_n=force_n),
            compliance_run(tmp_path / "exp2.db", "experiment", 2.0, tau_s=0.2, force_n=force_n),
        ]
    )


def test_the_figures_16_17_statements_follow_the_samples(tmp_path: Path) -> None:
    slower = _compliance(tmp_path / "a", exp_tau=2.0, force_n=12.0)
    reach, push = compliance_statements(slower, "compliance")
    assert approach_time_s(slower[1]) == pytest.approx(2.0 * math.log(10), abs=0.011)
    assert reach.holds is True and push.holds is True
    faster = _compliance(tmp_path / "b", exp_tau=0.5, force_n=-3.0)
    reach, push = compliance_statements(faster, "compliance")
    assert reach.holds is False  # the experiment gets there first: the paper's observation does not hold
    assert push.holds is False  # a force pulling away from the target
    assert "-3.0 N" in push.evidence


@pytest.mark.parametrize(("exp_tau", "verdict"), [(2.0, True), (0.5, False)])
def test_a_false_statement_is_a_miss_on_the_scorecard(tmp_path: Path, exp_tau: float, verdict: bool) -> None:
    dbs = [
        compliance_run(tmp_path / "sim.db", "simulation", 0.5, tau_s=1.0, force_n=10.0),
        compliance_run(tmp_path / "exp.db", "experiment", 0.5, tau_s=exp_tau, force_n=10.0),
        *(sweep_step_run(tmp_path / f"s{k}.db", "experiment", k, stretch=1.0) for k in (20.0, -20.0, 50.0)),
    ]
    inputs = ReportInputs(
        name="synthetic",
        description="",
        campaign_file="x.toml",
        campaign_sha256="0" * 64,
        columns={"simulation": "linear", "experiment": "nonlinear"},
        db_paths=dbs,
        table1=None,
        table2=None,
        table3=None,
        deflection_delays_s=(0.5,),
        table1_sweep="position_sweep",
        compliance="compliance",
        experiments={"compliance": "compliance", "position_sweep": "position_step_sweep"},
    )
    files = build_report(inputs, tmp_path / "out")
    summary = json.loads(files.summary.read_text())
    checks = {c["name"]: c for c in summary["fidelity"]}
    reach = next(c for name, c in checks.items() if name.startswith("At the smallest ks"))
    assert reach["passed"] is verdict
    # the sweep is gated on its median and its worst case, both read from the three steps
    assert "Table 1 rise_s, median of 3 steps vs paper" in checks
    assert "Table 1 rise_s, worst of 3 steps vs paper" in checks
    assert summary["table1_sweep"]["experiment"]["median"]["rise_s"] > 0
    md = files.markdown.read_text()
    assert "Figures 16-17" in md and ("FALSE" in md) is (not verdict)
