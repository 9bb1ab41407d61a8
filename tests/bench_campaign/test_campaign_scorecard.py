"""The scorecard on synthetic runs: a fixed denominator, sweeps read per direction as median and worst case,
the end stops and soft limits, the simulation against the paper's simulation with its reason, statements
that can be false; every check fed data where it must pass and data where it must fail."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from campaign_synthetic import REGISTERS, SYNTHETIC_CAMPAIGN, compliance_run, results_folder, sweep_step_run

from bench.campaign.loader import load_campaign
from bench.campaign.runner import report_inputs
from bench.experiments.kinds import KINDS
from bench.report.build import ReportInputs, analyse
from bench.report.kinds import ReportContext
from bench.report.limits import stroke_reading
from bench.report.metrics import SENSOR_STEP, step_metrics
from bench.report.paper_data import SIMULATION_REASONS
from bench.report.reference import bank_from_registers, quantize_force_n, quantize_position_mm, simulate_step
from bench.report.runs import load_runs, read_runs
from bench.report.scorecard import by_key
from bench.report.statements import approach_time_s, compliance_statements
from bench.report.sweeps import summarize_sweep, sweep_figure
from protocol.constants import FaultBit

PAPER_T1 = {"rise_s": 0.80, "settling_s": 1.12, "ess_pct": 0.03}

FIGURES_OF_THE_PAPER_CAMPAIGN = 46
"""Table 1: 5 simulation, 5 on the table's step, 10 over the sweep (2 directions x median and worst of rise
and settling, median e_ss); Table 2: 5 + 4 + 10; Figures 13 and 12/15: 2; Table 3: 3; Figures 16-17: 2."""


def _checks(tmp_path: Path, **per_run: dict) -> dict:
    results = results_folder(tmp_path, SYNTHETIC_CAMPAIGN, **per_run)
    inputs = report_inputs(load_campaign(results.campaign_copy), results, None)
    runs, bad = read_runs(inputs.db_paths)
    assert bad == []
    result = analyse(inputs, runs, ReportContext(inputs.deflection_delays_s, kinds=KINDS))
    assert len(result.checks) == FIGURES_OF_THE_PAPER_CAMPAIGN
    return by_key(result.checks)


def _empty_inputs(**tables: str | None) -> ReportInputs:
    return ReportInputs(
        name="none",
        description="",
        campaign_file="x.toml",
        campaign_sha256="0" * 64,
        columns={},
        db_paths=[],
        table1=tables.get("table1"),
        table2=None,
        table3=None,
        kinds=KINDS,
        deflection_delays_s=(0.5,),
    )


def test_the_denominator_is_every_figure_of_the_paper_campaign(tmp_path: Path) -> None:
    """A campaign that runs nothing misses every figure, with the reason; one that runs only Table 1 misses
    the rest: the count of figures never shrinks to what ran."""
    nothing = analyse(_empty_inputs(), [], ReportContext()).checks
    assert len(nothing) == FIGURES_OF_THE_PAPER_CAMPAIGN
    assert not any(c.passed for c in nothing)
    assert all(c.note.startswith("not ") for c in nothing), [
        c.note for c in nothing if not c.note.startswith("not")
    ]
    some = _checks(tmp_path)
    assert set(some) == {c.key for c in nothing}  # the same figures, whatever ran
    assert some["table1.sweep.+1.rise_s.median"].note.startswith("ours")  # measured
    assert some["figure13.ess_pct"].passed  # ran, and within target
    assert (
        not some["table2.step.rise_s"].passed
        and "no experiment for Table 2" in some["table2.step.rise_s"].note
    )
    assert not some["table3.0.5"].passed and "compliance-with-mass" in some["table3.0.5"].note
    assert not some["figures12_15.ess_pct"].passed and "force_multistep" in some["figures12_15.ess_pct"].note


def test_a_run_that_reaches_the_end_stop_fails_every_figure_read_from_it(tmp_path: Path) -> None:
    """The table's step dipping to 0 mm fails its stroke figure and every figure read from the run (even a
    rise within target), with the reason; the same step without the dip passes its stroke figure."""
    stop = _checks(tmp_path / "stop", **{"experiment/position_step/r1": {"dip_to_mm": 0.0}})
    clean = _checks(tmp_path / "clean")
    assert not stop["table1.step.stroke"].passed
    assert "reached the end stop at 0 mm" in stop["table1.step.stroke"].note
    assert clean["table1.step.stroke"].passed and clean["table1.step.stroke"].value == 0
    for f in ("rise_s", "settling_s", "ess_pct", "overshoot_pct"):
        assert (
            not stop[f"table1.step.{f}"].passed
            and "FAIL: reached the end stop" in stop[f"table1.step.{f}"].note
        )
    assert clean["table1.step.ess_pct"].passed and clean["table1.step.overshoot_pct"].passed
    # the reference step rises in 0.54 s (33 % short of the paper's 0.80 s): slowed 1.4x it is within 30 %
    assert not clean["table1.step.rise_s"].passed
    slow = _checks(tmp_path / "slow", **{"experiment/position_step/r1": {"stretch": 1.4}})
    assert slow["table1.step.rise_s"].passed and slow["table1.step.settling_s"].passed
    off = _checks(tmp_path / "offset", **{"experiment/position_step/r1": {"offset": 0.2, "stretch": 1.4}})
    assert not off["table1.step.ess_pct"].passed and off["table1.step.ess_pct"].value == pytest.approx(0.25)


def test_a_sweep_step_at_the_end_stop_counts_as_never_in_its_direction(tmp_path: Path) -> None:
    """One retracting step dips to the stop: its direction's worst case is never, with the reason; the
    extending direction, read from its own steps, is untouched."""
    key = "experiment/position_sweep[step_mm=-50]/r1"
    hit = _checks(tmp_path / "hit", **{key: {"dip_to_mm": 0.3}})
    clean = _checks(tmp_path / "clean")
    worst = hit["table1.sweep.-1.settling_s.worst"]
    assert worst.value == math.inf and not worst.passed and "FAIL: reached the end stop" in worst.note
    assert clean["table1.sweep.-1.settling_s.worst"].value < math.inf
    for k in ("rise_s.median", "rise_s.worst", "settling_s.median", "settling_s.worst"):
        assert hit[f"table1.sweep.+1.{k}"] == clean[f"table1.sweep.+1.{k}"]


def test_sweep_figures_per_direction_follow_their_own_steps(tmp_path: Path) -> None:
    """Slowing the extending steps 2x moves the extending medians and not the retracting ones; a median within
    30 % passes and one beyond fails, read from the samples."""
    base = _checks(tmp_path / "base")
    slow = {f"experiment/position_sweep[step_mm={s:g}]/r1": {"stretch": 2.0} for s in (20.0, 50.0)}
    slowed = _checks(tmp_path / "slow", **slow)
    up, down = "table1.sweep.+1.rise_s.median", "table1.sweep.-1.rise_s.median"
    assert slowed[up].ours == pytest.approx(2.0 * base[up].ours, abs=0.02)
    assert slowed[down] == base[down]
    # the reference loop rises in about 0.44 s: 45 % short of the paper's 0.80 s; slowed 2x, 10 % long
    assert not base[up].passed and slowed[up].passed
    # the worst rise, 0.43 s, is 46 % short (within 50 %); one step slowed 3x is 61 % long
    assert base["table1.sweep.+1.rise_s.worst"].passed
    three = _checks(tmp_path / "three", **{"experiment/position_sweep[step_mm=20]/r1": {"stretch": 3.0}})
    assert (
        not three["table1.sweep.+1.rise_s.worst"].passed
        and "at step_mm=20" in three["table1.sweep.+1.rise_s.worst"].note
    )
    # settling about 0.80 s (29 % short of 1.12 s) passes; slowed 2x (43 % long) the median misses, the worst
    # (within 50 %) passes
    settle = "table1.sweep.+1.settling_s"
    assert base[f"{settle}.median"].passed and base[f"{settle}.worst"].passed
    assert not slowed[f"{settle}.median"].passed and slowed[f"{settle}.worst"].passed
    offset = {f"experiment/position_sweep[step_mm={s:g}]/r1": {"offset": 0.5} for s in (20.0, 50.0)}
    off = _checks(tmp_path / "offset", **offset)
    assert base["table1.sweep.+1.ess_pct.median"].passed and not off["table1.sweep.+1.ess_pct.median"].passed


def test_the_simulation_is_held_against_the_papers_simulation_with_the_reason(tmp_path: Path) -> None:
    """A simulated step that settles within 10 % of the paper's 0.79 s passes; one that does not misses with
    the reason docs/paper.md gives. Against python-control the same runs agree (they are its response)."""
    base = _checks(tmp_path / "base")
    settles = base["table1.simulation.settling_s.paper"].ours
    matched = _checks(tmp_path / "matched", **{"simulation/position_step/r1": {"stretch": 0.79 / settles}})
    check = matched["table1.simulation.settling_s.paper"]
    assert check.passed and "why" not in check.note
    slowed = _checks(tmp_path / "slowed", **{"simulation/position_step/r1": {"stretch": 1.3}})
    check = slowed["table1.simulation.settling_s.paper"]
    assert not check.passed and "why: the paper's stated parameters" in check.note
    # the rise: 0.54 s is 5 % from the paper's 0.57 s; slowed 1.3x, 23 % long
    assert base["table1.simulation.rise_s.paper"].passed
    assert (
        not slowed["table1.simulation.rise_s.paper"].passed
        and "why:" in slowed["table1.simulation.rise_s.paper"].note
    )
    for f in ("rise_s", "settling_s"):
        assert base[f"table1.simulation.{f}.python_control"].passed
        assert not slowed[f"table1.simulation.{f}.python_control"].passed  # no longer the reference
    offset = _checks(tmp_path / "offset", **{"simulation/position_step/r1": {"offset": 0.2}})
    assert (
        base["table1.simulation.ess_pct.paper"].passed
        and not offset["table1.simulation.ess_pct.paper"].passed
    )


def test_overshoot_and_the_multistep_levels_are_read_from_the_samples(tmp_path: Path) -> None:
    clean = _checks(tmp_path / "clean")
    assert clean["table1.step.overshoot_pct"].passed and clean["table1.step.overshoot_pct"].value < 5.0
    # a dip to 8 mm on a step to 20 mm: 15 % overshoot of the 80 mm step, within the soft limits
    over = _checks(tmp_path / "over", **{"experiment/position_step/r1": {"dip_to_mm": 8.0}})
    assert over["table1.step.stroke"].passed
    assert over["table1.step.overshoot_pct"].value == pytest.approx(15.0, abs=0.1)
    assert not over["table1.step.overshoot_pct"].passed
    assert clean["figure13.ess_pct"].passed
    off = _checks(tmp_path / "off", **{"experiment/position_multistep/r1": {"offset": 0.5}})
    # 0.5 mm short of each level: 1 % of the 50 mm step, 1.27 % of the 39.5 mm one from where it was held
    levels = (100 * 0.5 / 50, 100 * 0.5 / 39.5)
    assert not off["figure13.ess_pct"].passed
    assert off["figure13.ess_pct"].value == pytest.approx(sum(levels) / 2, abs=0.02)


def test_the_soft_limits_are_read_from_the_samples_and_the_registers() -> None:
    t = np.arange(0.0, 2.0, 0.01)
    inside = stroke_reading(t, np.linspace(100.0, 197.9, t.size), REGISTERS)
    assert inside.ok and inside.reason() == ""
    beyond = stroke_reading(t, np.linspace(100.0, 198.5, t.size), REGISTERS)
    assert not beyond.ok and beyond.end_stop_samples == 0 and "above SOFT_MAX 198 mm" in beyond.reason()
    tighter = stroke_reading(t, np.linspace(100.0, 197.9, t.size), {**REGISTERS, "SOFT_MAX": 150.0})
    assert not tighter.ok and "above SOFT_MAX 150 mm" in tighter.reason()
    stop = stroke_reading(t, np.linspace(100.0, 200.0, t.size), REGISTERS)
    assert stop.high_stop_samples > 0 and "end stop at 200 mm" in stop.reason()
    faults = np.where(t >= 1.5, int(FaultBit.SOFT_LIMIT), 0)
    latched = stroke_reading(t, np.linspace(100.0, 198.5, t.size), REGISTERS, faults)
    assert "SOFT_LIMIT fault latched at 1.50 s" in latched.reason()


def test_a_sweeps_median_and_worst_case_come_from_every_step(tmp_path: Path) -> None:
    stretches = {20.0: 1.0, -20.0: 1.5, 50.0: 2.0, -50.0: 2.5}
    dbs = [sweep_step_run(tmp_path / f"s{k}.db", "experiment", k, stretch=v) for k, v in stretches.items()]
    dbs.append(sweep_step_run(tmp_path / "stall.db", "experiment", -80.0, stall=True))
    (summary,) = summarize_sweep(load_runs(dbs), "position_sweep", PAPER_T1, KINDS).values()
    assert [s.label for s in summary.steps] == [f"step_mm={k:g}" for k in (*stretches, -80.0)]
    rises = [s.metrics.rise_s for s in summary.steps[:4]]
    # slowing a step in time slows its rise by the same factor
    assert rises[1] == pytest.approx(1.5 * rises[0], abs=0.02)
    rise = summary.figures["rise_s"]
    # the stalled step never rises: it counts as never, moves the median and is the worst case
    assert rise.worst == math.inf and rise.worst_step == "step_mm=-80"
    assert rise.median == pytest.approx(sorted(rises)[2], abs=1e-9)
    assert summary.steps[4].metrics is not None and math.isnan(summary.steps[4].metrics.rise_s)
    # per direction: the retracting steps are -20, -50 and the stalled -80
    down = summary.by_direction[-1]["rise_s"]
    assert (
        len(down.values) == 3 and down.worst == math.inf and down.median == pytest.approx(rises[3], abs=1e-9)
    )
    assert summary.by_direction[1]["rise_s"].values == pytest.approx((rises[0], rises[2]))


def test_the_worst_timing_is_the_one_furthest_from_the_paper_either_way() -> None:
    fig = sweep_figure("rise_s", ["a", "b", "c"], [0.05, 0.9, 1.3], paper=0.80)
    assert fig.worst_step == "a"  # 94 % too fast misses by more than 62 % too slow
    fig = sweep_figure("ess_pct", ["a", "b"], [0.5, 0.01], paper=0.03)
    assert fig.worst_step == "a"  # an error's worst is its largest


def _compliance(tmp_path: Path, taus: dict[float, float], sim_tau: float = 1.0) -> list:
    tmp_path.mkdir()
    dbs = [compliance_run(tmp_path / "sim.db", "simulation", 0.5, tau_s=sim_tau, force_n=10.0)]
    dbs += [
        compliance_run(tmp_path / f"exp{k}.db", "experiment", k, tau_s=t, force_n=5.0)
        for k, t in taus.items()
    ]
    return load_runs(dbs)


def test_the_figures_16_17_statements_follow_the_samples(tmp_path: Path) -> None:
    """Slower at the smallest ks than the simulation, and Figure 17's ordering (the smaller ks, the later),
    each true on runs that bear it out and false on runs that do not."""
    ordered = _compliance(tmp_path / "a", {0.5: 2.0, 1.0: 1.0, 2.0: 0.2})
    reach, order = compliance_statements(ordered, "compliance")
    assert approach_time_s(ordered[1]) == pytest.approx(2.0 * math.log(10), abs=0.011)
    assert reach.holds is True and order.holds is True
    assert "at ks 0.5" in order.evidence and "at ks 2" in order.evidence
    swapped = _compliance(tmp_path / "b", {0.5: 0.5, 1.0: 1.0, 2.0: 0.2})
    reach, order = compliance_statements(swapped, "compliance")
    assert reach.holds is False  # the experiment gets there first: the paper's observation does not hold
    assert order.holds is False  # ks 0.5 gets there before ks 1
    single = _compliance(tmp_path / "c", {0.5: 2.0})
    assert compliance_statements(single, "compliance")[1].holds is None  # an ordering needs two ks
    assert [s.holds for s in compliance_statements([], None)] == [None, None]


def test_no_statement_holds_by_construction(tmp_path: Path) -> None:
    """Figure 16's 'the force is positive' holds by Newton for any plant, so it is not among the checks."""
    runs = _compliance(tmp_path / "a", {0.5: 2.0, 1.0: 1.0})
    texts = [s.text for s in compliance_statements(runs, "compliance")]
    assert len(texts) == 2 and not any("sign" in t or "positive" in t for t in texts)


@pytest.mark.parametrize(
    ("quantity", "step", "rise_s", "settling_s"),
    [
        ("position", 10.0, 0.43, 0.78),  # small enough not to saturate the PWM
        ("position", 80.0, 0.54, 0.93),  # the campaign's step
        ("position", 90.0, 0.57, 0.98),  # where the rise reaches Table 1's simulated 0.57 s
        ("force", 30.0, 0.26, 0.48),
        ("force", 120.0, 0.26, 0.50),
    ],
)
def test_the_reasons_beside_the_simulation_column_are_what_the_stated_parameters_give(
    quantity: str, step: float, rise_s: float, settling_s: float
) -> None:
    """docs/paper.md and paper_data.SIMULATION_REASONS quote the python-control loop on eq 6/7 with the
    paper's parameters: the figures they quote are recomputed here, so the reasons follow the code."""
    bank = bank_from_registers(REGISTERS, quantity)
    quantize = quantize_position_mm if quantity == "position" else quantize_force_n
    start = 100.0 if quantity == "position" else 0.0
    target = start - step if quantity == "position" else step
    for law in ("paper", "offset_free"):
        resp = simulate_step(
            bank,
            law,
            ts_s=0.01,
            initial=start,
            reference=target,
            duration_s=4.0,
            pwm_limit=255,
            quantize=quantize,
        )
        m = step_metrics(
            resp.time_s,
            resp.output,
            t_step_s=0.0,
            initial=start,
            reference=target,
            settling_floor=SENSOR_STEP[quantity],
        )
        assert m.rise_s == pytest.approx(rise_s, abs=0.015), law
        assert m.settling_s == pytest.approx(settling_s, abs=0.015), law
    if quantity == "position" and step in (80.0, 90.0):  # the figures the reasons quote
        assert (
            f"{settling_s:.2f} s"
            in SIMULATION_REASONS[("table1", "settling_s" if step == 80.0 else "rise_s")]
        )


FORCE_CAMPAIGN = """
[campaign]
name = "force"
[columns.simulation]
plant = "linear"
[columns.experiment]
plant = "nonlinear"
[[experiment]]
name = "force_step"
kind = "force_step"
clamp_mm = 30.0
target_n = 90.0
pre_s = 1.0
duration_s = 4.0
[[experiment]]
name = "force_sweep"
kind = "force_step_sweep"
columns = ["experiment"]
clamp_mm = 30.0
step_n = [30.0, -30.0]
pre_s = 1.0
duration_s = 4.0
[report]
table2 = "force_step"
table2_sweep = "force_sweep"
"""


def test_table_2_is_read_from_force_runs_per_direction(tmp_path: Path) -> None:
    """Table 2's figures from force runs: the simulation against python-control passes (it is its response),
    against the paper's 0.16 s rise it misses with the reason; the table's step slowed to the paper's pace
    passes; the sweep reads loading and unloading apart, each passing or missing on its own steps."""
    paced = {"stretch": 1.4}
    slowed = {"experiment/force_step/r1": paced, "experiment/force_sweep[step_n=-30]/r1": {"stretch": 2.0}}
    results = results_folder(tmp_path, FORCE_CAMPAIGN, **slowed)
    inputs = report_inputs(load_campaign(results.campaign_copy), results, None)
    runs, _ = read_runs(inputs.db_paths)
    checks = by_key(analyse(inputs, runs, ReportContext(inputs.deflection_delays_s, kinds=KINDS)).checks)
    assert checks["table2.simulation.rise_s.python_control"].passed
    assert (
        not checks["table2.simulation.rise_s.paper"].passed
        and "why:" in checks["table2.simulation.rise_s.paper"].note
    )
    assert checks["table2.step.rise_s"].passed  # 0.27 s x 1.4 = 0.38 s against 0.3616 s
    # loading: 0.26 s, 28 % short of 0.3616 s (within 30 %); unloading slowed 2x: 0.52 s, 44 % long
    assert checks["table2.sweep.+1.rise_s.median"].passed
    assert not checks["table2.sweep.-1.rise_s.median"].passed
    assert checks["table2.sweep.+1.rise_s.median"].name.startswith("Table 2 sweep, loading")
    assert checks["table2.sweep.-1.rise_s.median"].name.startswith("Table 2 sweep, unloading")
    assert checks["table2.sweep.-1.rise_s.median"].ours == pytest.approx(
        2.0 * checks["table2.sweep.+1.rise_s.median"].ours, abs=0.02
    )
