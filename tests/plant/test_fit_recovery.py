"""``pneumo-bench fit-plant runs`` recovers the parameters of a plant from runs recorded on that plant.

The recordings are real: a small campaign run by ``pneumo-bench campaign run`` on the emulator, its
plant three parameters away from a fixed base plant (the ``ideal_valves_and_supply`` preset, so that the
test does not move with the default plant). The fit starts from that base, moves those three parameters
within a narrowed range (a user who knows the rig's size narrows as much), a small population, and must
land within 10 % of the truth wherever its own sensitivity ranking says the recordings determine the
parameter (and the ranking must say so of at least two of them: a test in which the data determine
nothing would prove nothing).
"""

from __future__ import annotations

import json
import subprocess
import tomllib
from pathlib import Path

import pytest

from bench.campaign.schema import merge_tables
from bench.fit.recorded import RecordedTarget
from emulator import check_plant_params, plant_preset
from emulator.plant.presets import preset_path
from tests.helpers.processes import ENV, bench_argv

TRUTH = {
    "valves.c_exhaust_1_dm3_s_bar": 0.034,
    "valves.c_exhaust_2_dm3_s_bar": 0.021,
    "valves.c_supply_1_dm3_s_bar": 0.10,
}
"""The recorded plant: the base preset with these (its own: 0.0285, 0.0265, 0.077)."""
BASE = "ideal_valves_and_supply"

RANGES = {
    "valves.c_exhaust_1_dm3_s_bar": (0.018, 0.05),
    "valves.c_exhaust_2_dm3_s_bar": (0.015, 0.045),
    "valves.c_supply_1_dm3_s_bar": (0.05, 0.16),
}

CAMPAIGN = """
[campaign]
name = "recorded"
description = "recordings of one plant for the fit's recovery test"
board = 0x10
seed = 1
telemetry_period_ticks = 1

[columns.experiment]
plant = "nonlinear"
plant_params = { valves = { c_exhaust_1_dm3_s_bar = 0.034, c_exhaust_2_dm3_s_bar = 0.021, \
  c_supply_1_dm3_s_bar = 0.1 } }
registers = { POSITION_DEADBAND = 0.05, FORCE_PWM_DITHER = 1, PWM_DEADZONE = 40 }

[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500

[[experiment]]
name = "retract"
kind = "position_step"
start_mm = 140.0
target_mm = 60.0
pre_s = 0.5
duration_s = 3.0

[[experiment]]
name = "extend"
kind = "position_step"
start_mm = 60.0
target_mm = 140.0
pre_s = 0.5
duration_s = 3.0

[[experiment]]
name = "force"
kind = "force_step"
clamp_mm = 30.0
start_n = 0.0
target_n = 60.0
pre_s = 0.5
duration_s = 2.0
"""


def _value(tables: dict, dotted: str) -> float:
    section, key = dotted.split(".", 1)
    return float(tables[section][key])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Three runs recorded by ``pneumo-bench campaign run`` on the emulator with the TRUTH plant."""
    folder = tmp_path_factory.mktemp("recorded")
    campaign = folder / "recorded.toml"
    campaign.write_text(CAMPAIGN, encoding="utf-8")
    results = folder / "results"
    subprocess.run(
        bench_argv(
            "campaign", "run", str(campaign), "--plant-params", str(preset_path(BASE)), "--out", str(results)
        ),
        env=ENV,
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    found = sorted((results / "runs" / "experiment").glob("*.db"))
    assert len(found) == 3
    return found


def _fit(*args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        bench_argv("fit-plant", *args), env=ENV, capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.timeout(900)
def test_the_recorded_runs_target_recovers_the_parameters_the_data_determine(
    recordings: list[Path], tmp_path: Path
) -> None:
    # a run replayed in process on the recorded plant gives the emulator's samples bit for bit
    truth = merge_tables(plant_preset(BASE), {"valves": {k.split(".", 1)[1]: v for k, v in TRUTH.items()}})
    replayed = RecordedTarget.from_paths(recordings).evaluate(truth)
    assert replayed.failures == [] and all(f.value == 0.0 for f in replayed.figures)
    fit = tmp_path / "fit"
    ranges = [arg for name, (lo, hi) in RANGES.items() for arg in ("--range", f"{name}={lo}:{hi}")]
    done = _fit(
        "runs",
        *map(str, recordings),
        "--out",
        str(fit),
        "--base",
        BASE,
        "--vary",
        ",".join(TRUTH),
        *ranges,
        "--popsize",
        "6",
        "--maxiter",
        "20",
        "--seed",
        "3",
        "--workers",
        "2",
        "--plant-impl",
        "c",  # the evaluations on the C plant; the replay above checked the Python one
        "--json",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    plant = tomllib.loads(Path(summary["plant_file"]).read_text(encoding="utf-8"))
    assert plant["kind"] == "nonlinear"
    report = json.loads((fit / "fit_report.json").read_text(encoding="utf-8"))
    determined = [s["name"] for s in report["sensitivity"] if s["determined"]]
    assert len(determined) >= 2, report["sensitivity"]
    for name in determined:
        assert _value(plant, name) == pytest.approx(TRUTH[name], rel=0.10), (name, report["sensitivity"])
    # the plant file is what --plant-params takes: the emulator accepts it as it is
    tables = {k: v for k, v in plant.items() if k != "kind"}
    check_plant_params("nonlinear", tables)


@pytest.mark.timeout(600)
def test_a_fit_stopped_by_its_budget_resumes_from_its_journal(recordings: list[Path], tmp_path: Path) -> None:
    fit = tmp_path / "fit"
    name = "valves.c_exhaust_2_dm3_s_bar"
    common = ("--vary", name, "--range", f"{name}={RANGES[name][0]}:{RANGES[name][1]}")
    first = _fit(
        "runs",
        str(recordings[0]),
        "--out",
        str(fit),
        *common,
        "--base",
        BASE,
        "--budget",
        "6",
        "--workers",
        "1",
        "--no-sensitivity",
    )
    assert first.returncode == 0, first.stderr[-3000:]
    lines = (fit / "evaluations.jsonl").read_text().splitlines()
    assert len(lines) == 6
    # finish: the best of the journal measured and written, no new candidate evaluated
    (fit / "plant.toml").unlink()
    ended = _fit("finish", str(fit), "--workers", "1", "--no-sensitivity", "--json")
    assert ended.returncode == 0, ended.stderr[-3000:]
    assert (fit / "evaluations.jsonl").read_text().splitlines() == lines
    best = min(json.loads(line)["loss"] for line in lines)
    assert json.loads(ended.stdout.strip().splitlines()[-1])["best_loss"] == pytest.approx(best)
    assert (fit / "plant.toml").is_file()
    again = _fit("resume", str(fit), "--budget", "10", "--workers", "1", "--json")
    assert again.returncode == 0, again.stderr[-3000:]
    after = (fit / "evaluations.jsonl").read_text().splitlines()
    assert after[:6] == lines and len(after) == 10  # the first six came from the journal
    assert "6 already in" in again.stderr
    # its report does not pass the resumed run's wall time off as the whole fit's
    report = (fit / "fit_report.md").read_text()
    assert "found 6 evaluations in the journal of an earlier one" in report
    assert json.loads((fit / "fit_report.json").read_text())["from_journal"] == 6
    state = json.loads((fit / "state.json").read_text())
    assert state["done"] and state["evaluations"] == 10
    # a second fit into the same folder is refused, and nothing of the first is touched
    refused = _fit("runs", str(recordings[0]), "--out", str(fit), *common, "--budget", "3")
    assert refused.returncode == 2 and "already holds a fit" in refused.stderr
    assert (fit / "evaluations.jsonl").read_text().splitlines() == after


@pytest.mark.timeout(600)
def test_a_fit_runs_its_evaluations_on_a_dask_cluster(
    recordings: list[Path], tmp_path: Path, dask_scheduler: str
) -> None:
    # the session's cluster of real dask scheduler and worker processes (tests/conftest.py)
    fit = tmp_path / "fit"
    name = "valves.c_exhaust_2_dm3_s_bar"
    done = _fit(
        "runs",
        str(recordings[0]),
        "--out",
        str(fit),
        "--base",
        BASE,
        "--vary",
        name,
        "--budget",
        "6",
        "--scheduler",
        dask_scheduler,
        "--no-sensitivity",
        "--json",
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Dask cluster" in done.stderr
    assert len((fit / "evaluations.jsonl").read_text().splitlines()) == 6
    assert (fit / "plant.toml").is_file()
