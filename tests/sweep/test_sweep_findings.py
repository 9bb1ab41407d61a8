"""The sweep findings of a first use as a new user would make it, each run the way a user runs it
(``python -m bench sweep ...`` on this checkout) and asserting what the user wants: the built-in sweeps run
every task and write their report, ``check`` refuses what ``run`` would, a nominal point that fails its own
criteria says so first, a deterministic failure is run once, docs/sweeps.md's examples run, bad files are
refused with the file, the key and the reason, and a SIGKILLed driver leaves no process behind."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import pytest
from helpers.processes import ENV, ROOT, bench_argv
from sweep_helpers import SHORT_CAMPAIGN, sweep_file

from bench.campaign.registers import RegisterSettingError, bank_settings
from bench.sweep.spec import load_sweep
from bench.sweep.store import read_rows
from bench.sweep.units import fmt, label

PAPER = ROOT / "bench" / "campaigns" / "paper.toml"
BUDGET = 2
"""Tasks of a built-in sweep run on a budget (--max-tasks): one task per worker of the two."""
SWEEP_TIMEOUT_S = 600
NOT_INSTALLED = """import sys


class NotInstalled:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {modules!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}")


sys.meta_path.insert(0, NotInstalled())
"""
"""Prepended to a docs example: the modules named cannot be imported."""


def bench(*args: str, env: dict[str, str] | None = None, timeout: float = SWEEP_TIMEOUT_S) -> Any:
    return subprocess.run(
        bench_argv(*args), env=env or ENV, capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def budget_run(name: str, out: Path) -> tuple[Any, dict[str, Any], list[dict[str, Any]]]:
    """``sweep run NAME --max-tasks BUDGET``: the process, its JSON summary and the rows by index."""
    done = bench(
        "sweep", "run", name, "--max-tasks", str(BUDGET), "--workers", "2", "--out", str(out), "--json"
    )
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    rows = sorted(read_rows(out).to_pylist(), key=lambda r: r["index"])
    return done, summary, rows


def assert_report(out: Path, summary: dict[str, Any], done: Any) -> None:
    """The report is written, and a nominal point that fails its criteria is said first, with the values:
    on stdout (stderr with --json) before any task line, and at the top of report.md."""
    report = (out / "report.md").read_text()
    assert summary["report"] == str(out / "report.md") and (out / "report.html").is_file()
    nominal = json.loads((out / "sweep.json").read_text())["nominal"]
    missed = [c for c in nominal["criteria"] if not c["holds"]]
    assert (not missed) == nominal["passed"] == summary["nominal_passed"]
    if missed:
        first = report.split("\n## ", 2)[1]
        assert first.startswith("Warning: the nominal point fails the sweep's own criteria")
        lines = done.stderr.splitlines()
        warning = next(i for i, line in enumerate(lines) if line.startswith("WARNING: the nominal point"))
        assert warning < min(i for i, line in enumerate(lines) if line.startswith("[1/"))
        for c in missed:
            value = f"{c['metric']} = {fmt(c['metric'], c['value'])} (required {c['bound']})"
            assert value in first and value in lines[warning]


@pytest.fixture(scope="module")
def robustness_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any, dict[str, Any], list[dict]]:
    out = tmp_path_factory.mktemp("robustness") / "robustness"
    return (out, *budget_run("robustness", out))


def test_the_robustness_sweep_runs_every_task_on_a_budget(robustness_run: tuple) -> None:
    out, done, summary, rows = robustness_run
    spec = load_sweep(ROOT / "bench" / "campaigns" / "sweeps" / "robustness.toml", max_tasks=BUDGET)
    assert summary["tasks"] == BUDGET and [r["index"] for r in rows] == list(spec.indices)
    assert summary["statuses"] == {"completed": BUDGET, "failed": 0, "timeout": 0}
    latched = 0
    for row in rows:  # every run of every task completed, nothing retried
        assert row["runs_completed"] == row["runs"] == 2 and row["attempts"] == 1, row
        # no SENSOR fault (the calibration's, fixed) and none in the force loop; a position step that
        # overshoots out of the soft stroke on a sampled plant latches SOFT_LIMIT, as the board must: a
        # finding of that plant, counted in the report's outcomes
        assert row["faults"] in ("", "position_step: SOFT_LIMIT"), row
        assert row["metric.force_step.fault_bits"] == 0.0, row
        latched += row["faults"] != ""
    assert_report(out, summary, done)
    outcomes = (out / "report.md").read_text().split("## Outcomes", 1)[1].split("\n## ", 1)[0]
    if latched:
        assert re.search(rf"\| a fault latched \| {latched} \|", outcomes), outcomes
    else:
        assert "a fault latched" not in outcomes, outcomes


@pytest.fixture(scope="module")
def design_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any, dict[str, Any], list[dict]]:
    out = tmp_path_factory.mktemp("design") / "design"
    return (out, *budget_run("design", out))


def test_the_design_sweep_runs_every_task_on_a_budget(design_run: tuple) -> None:
    out, done, summary, rows = design_run
    spec = load_sweep(ROOT / "bench" / "campaigns" / "sweeps" / "design.toml", max_tasks=BUDGET)
    assert [r["index"] for r in rows] == list(spec.indices) and len(rows) == BUDGET
    for row, i in zip(rows, spec.indices, strict=True):
        try:  # the designer's verdict on this point, asked independently of the sweep
            bank_settings("position", spec.task_campaign(i)["gains"]["position"])
            refused = None
        except RegisterSettingError as exc:
            refused = exc.reason
        if refused is None:  # a design the designer takes runs to its end
            assert row["status"] == "completed" and row["runs_completed"] == row["runs"] == 1, row
        else:  # a refused design is the sweep's finding, recorded once with the designer's reason
            assert row["status"] == "failed" and row["attempts"] == 1, row
            assert row["reason"] == f"campaign refused: gains.position: {refused}"
    assert summary["statuses"]["timeout"] == 0
    assert "Pareto front" in (out / "report.md").read_text()
    assert_report(out, summary, done)
    # resume keeps the budget: every task of it has its row, nothing runs again
    resumed = bench("sweep", "resume", str(out), "--workers", "1", "--json")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    again = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert (again["tasks"], again["skipped"], again["recorded"]) == (BUDGET, BUDGET, 0)


EXPONENT = re.compile(r"\d[eE][+-]\d")  # how Python writes 5.064e+05 (task ids are hex: no sign)


@pytest.mark.parametrize("name", ["robustness", "design"])
def test_the_sweep_report_reads_in_units_and_says_why_each_task_did_not_pass(
    name: str, request: pytest.FixtureRequest
) -> None:
    """The report of a built-in sweep as a user reads it: every value in its unit, no exponent and no NaN,
    each task's outcome told apart (a refused design, a missed criterion), the worst cases beside the
    nominal point with every broken criterion's value, and the parameters ranked per missed criterion."""
    out, _, _, rows = request.getfixturevalue(f"{name}_run")
    spec = load_sweep(ROOT / "bench" / "campaigns" / "sweeps" / f"{name}.toml", max_tasks=BUDGET)
    report = (out / "report.md").read_text()
    data = json.loads((out / "summary.json").read_text())
    nominal = json.loads((out / "sweep.json").read_text())["nominal"]
    body = report.split("## Runs of the sweep")[0]
    assert not EXPONENT.search(body), EXPONENT.search(body)
    assert "NaN" not in report
    # every task has its outcome, and it agrees with its row
    causes = data["cause_by_task"]
    assert sorted(int(k) for k in causes) == [r["index"] for r in rows]
    for r in rows:
        cause = causes[str(r["index"])]
        if r["passed"]:
            assert cause == "passed"
        elif r["status"] == "completed":
            assert cause in ("controller: a criterion missed", "a fault latched"), (cause, r)
        elif r["reason"].startswith("campaign refused"):
            assert cause == "campaign refused", (cause, r)
        else:
            assert cause not in ("passed", "controller: a criterion missed"), (cause, r)
        assert f"| {cause} | " in report  # the outcomes table counts it
    assert sum(data["causes"].values()) == len(rows)
    # the worst cases: one column per task after the nominal one, each parameter in its unit
    table = report.split("**The worst cases beside the nominal point**\n\n")[1].split("\n\n")[0].splitlines()
    worst = data["worst"]
    assert table[0] == "|  | nominal | " + " | ".join(f"task {w['index']}" for w in worst) + " |"
    for p in spec.parameters:
        cells = [
            fmt(p.name, v, with_unit=False)
            for v in (nominal["params"][p.name], *(w["params"][p.name] for w in worst))
        ]
        assert f"| {label(p.name)} | " + " | ".join(cells) + " |" in table
    for w in worst:  # every broken criterion with its value and its unit; else why the task did not complete
        metrics = w["metrics"]
        if w["status"] != "completed":
            assert not w["broken"] and f"task {w['index']}: {w['why']}" in report and w["why"]
            continue
        assert [b.split(" = ")[0] for b in w["broken"]] == [
            c.metric for c in spec.criteria if not c.holds(metrics[c.metric])
        ]
        for b, c in zip(
            w["broken"], [c for c in spec.criteria if not c.holds(metrics[c.metric])], strict=True
        ):
            assert b.startswith(f"{c.metric} = {fmt(c.metric, metrics[c.metric])} (required ") and b in report
    # the parameters ranked for each criterion some completed task missed (and only those)
    completed = [r for r in rows if r["status"] == "completed"]
    missed = {c.metric for c in spec.criteria for r in completed if not c.holds(r[f"metric.{c.metric}"])}
    assert set(data["influence"]) == missed
    for ranked in data["influence"].values():
        assert {f["parameter"] for f in ranked} == {p.name for p in spec.parameters}
        spreads = [f["spread"] for f in ranked]
        assert spreads == sorted(spreads, reverse=True) and all(0.0 <= v <= 1.0 for v in spreads)


def test_docs_sweeps_examples_run_with_the_sweep_extra(robustness_run: tuple) -> None:
    out = robustness_run[0]
    text = (ROOT / "docs" / "sweeps.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks and not re.findall(r"```(?!python|sh|toml|\n|text)", text)  # no pandas/SQL examples
    for code in blocks:
        assert "pandas" not in code and "polars" not in code
        script = code.replace("results/sweeps/robustness-20250101-120000", str(out))
        # the sweep extra only: pandas and polars cannot be imported, as after `pip install '.[sweep]'`
        guard = NOT_INSTALLED.format(modules=("pandas", "polars"))
        done = subprocess.run(
            [sys.executable, "-c", guard + script], env=ENV, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, (code, done.stderr[-2000:])
        assert done.stdout.strip(), code  # each example prints what it reads


def test_the_valve_calibration_of_a_fast_plant_latches_no_sensor_fault(tmp_path: Path) -> None:
    # the corner of the robustness sweep's ranges whose full-PWM run-ups are the fastest (1.5 m/s): a 20 mm
    # bore at 8 bar, least friction, no payload, the largest dead volumes. The encoder plausibility check
    # (then 1 m/s) latched SENSOR there during the valve calibration each task starts with, failing 1 of 12
    # tasks of the robustness sweep at seed 3 and 3-5 of 12 at seed 5.
    plant = tmp_path / "corner.toml"
    plant.write_text(
        'kind = "nonlinear"\n[cylinder]\nbore_mm = 20.0\ndead_volume_1_cm3 = 3.65\ndead_volume_2_cm3 = 3.25\n'
        "[air]\nsupply_pa = 800000.0\n[friction]\nstatic_n = 2.5\nviscous_n_s_m = 45.0\n"
        "[mechanics]\npayload_kg = 0.0\n"
    )
    record = tmp_path / "calibration.json"
    done = bench(
        "calibrate", "--plant-params", str(plant), "--speed", "max", "--no-write", "--out", str(record)
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(record.read_text())["registers"]["PWM_DEADZONE"] > 0
    assert "SENSOR" not in done.stderr


def test_sweep_check_refuses_what_sweep_run_refuses(tmp_path: Path) -> None:
    base = tmp_path / "base.toml"
    base.write_text(
        SHORT_CAMPAIGN.read_text().replace(
            'plant = "nonlinear"\n',
            'plant = "nonlinear"\nplant_params = { friction = { viscous_ns_m = 1.0 } }\n',
        )
    )
    path = sweep_file(
        tmp_path, 'sampler = "grid"\n[[parameter]]\nname = "registers.PWM_DEADZONE"\nvalues = [40]\n'
    )
    path.write_text(path.read_text().replace(str(SHORT_CAMPAIGN), str(base)))
    out = tmp_path / "out"
    check = bench("sweep", "check", str(path))
    run = bench("sweep", "run", str(path), "--out", str(out))
    assert check.returncode == run.returncode == 2, (check.stderr, run.stderr)
    for done in (check, run):
        assert f"{path}: sweep.campaign:" in done.stderr and "viscous_ns_m" in done.stderr, done.stderr
    assert not out.exists()
    # what made run refuse the built-in sweeps, a [report] key naming an experiment the sweep leaves out,
    # is cut with it (the built-in sweeps' tests run them)
    base.write_text(SHORT_CAMPAIGN.read_text() + '\n[report]\ntable2 = "fstep"\n')
    assert bench("sweep", "check", str(path)).returncode == 0


def test_sweep_check_refuses_a_misspelt_criterion_metric(tmp_path: Path) -> None:
    text = (ROOT / "bench" / "campaigns" / "sweeps" / "design.toml").read_text()
    text = text.replace('campaign = "../paper.toml"', f'campaign = "{PAPER}"')
    path = tmp_path / "design.toml"
    path.write_text(text.replace('metric = "position_step.settling_s"', 'metric = "position_step.settle_s"'))
    done = bench("sweep", "check", str(path))
    assert done.returncode == 2
    assert (
        f"{path}: criterion[0].metric: run position_step has no metric 'position_step.settle_s'"
        in done.stderr
    )
    listed = done.stderr.split("its metrics: ", 1)[1]
    assert "position_step.settling_s" in listed and "position_step.ess_pct" in listed


def test_a_nominal_that_fails_its_own_criteria_says_so_first(tmp_path: Path) -> None:
    body = 'sampler = "grid"\n[[parameter]]\nname = "registers.PWM_DEADZONE"\nvalues = [40]\n'
    body += '[[criterion]]\nmetric = "pstep.settling_s"\nmax = 0.01\n'
    out = tmp_path / "out"
    done = bench("sweep", "run", str(sweep_file(tmp_path, body)), "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    nominal = json.loads((out / "sweep.json").read_text())["nominal"]
    (criterion,) = nominal["criteria"]
    assert not criterion["holds"] and criterion["value"] > 0.01
    said = f"pstep.settling_s = {fmt('pstep.settling_s', criterion['value'])} (required <= 0.01)"
    assert said.endswith(" s (required <= 0.01)")  # the value in its unit
    first = done.stdout.splitlines()[0]  # stdout: before the report's path, the warning
    assert first.startswith("WARNING: the nominal point fails the sweep's own criteria") and said in first
    report = (out / "report.md").read_text().splitlines()
    assert report[2] == "## Warning: the nominal point fails the sweep's own criteria" and said in report[4]


def test_a_deterministic_failure_is_not_retried(tmp_path: Path) -> None:
    # a force limit of 0.5 N latches FORCE_LIMIT while the rod is held before the clamp: the force step's
    # mode change is refused, the same at every attempt (the emulator replays the run bit for bit)
    body = 'sampler = "grid"\nretries = 2\n[[parameter]]\nname = "registers.FORCE_LIMIT"\nvalues = [0.5]\n'
    out = tmp_path / "out"
    path = sweep_file(tmp_path, body, experiment="fstep")
    done = bench("sweep", "run", str(path), "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    (row,) = read_rows(out).to_pylist()
    assert row["status"] == "failed" and "FAULT_ACTIVE" in row["reason"] and "FORCE_LIMIT" in row["reason"]
    assert row["attempts"] == 1 and row["run_attempts"] == 1 and row["retry_reason"] == ""


@pytest.mark.parametrize(
    ("body", "key", "reason"),
    [
        ('[sweep]\nname = "z"\nx = ' + "[" * 50_000 + "]" * 50_000 + "\n", "sweep.x", "nested more than 16"),
        (
            '[sweep]\nname = "z"\nx = ' + "{a = " * 5_000 + "1" + "}" * 5_000 + "\n",
            "sweep.x",
            "nested more than",
        ),
        (
            '[sweep]\nname = "z"\ncampaign = "/dev/zero"\nsampler = "grid"\n',
            "sweep.campaign",
            "/dev/zero: is not",
        ),
        (f'[sweep]\nname = "{"a" * 300}"\ncampaign = "{PAPER}"\n', "sweep.name", "300 characters long"),
    ],
    ids=["arrays-50000-deep", "tables-5000-deep", "campaign-dev-zero", "name-300-characters"],
)
def test_a_bad_sweep_file_is_refused_with_file_key_and_reason(
    tmp_path: Path, body: str, key: str, reason: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(body)
    for action in (("check",), ("run", "--out", str(tmp_path / "out"))):
        done = bench("sweep", action[0], str(path), *action[1:], timeout=60)
        assert done.returncode == 2, done.stderr[-2000:]
        assert f"{path}: {key}: " in done.stderr and reason in done.stderr, done.stderr[-2000:]
        assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def _tagged(tag: str) -> list[int]:
    """The processes whose environment carries ``tag`` (the driver's descendants, reparented or not)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                environ = (entry / "environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if f"PNEUMO_TEST_TAG={tag}".encode() in environ:
                found.append(int(entry.name))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_sweep_run_leaves_no_process_behind(tmp_path: Path) -> None:
    body = 'sampler = "random"\nsamples = 4\n[[parameter]]\nname = "plant.friction.viscous_n_s_m"\n'
    body += 'distribution = "uniform"\nlow = 60.0\nhigh = 120.0\n'
    path = sweep_file(tmp_path, body)
    for k, delay_s in enumerate((0.0, 0.5, 2.5)):  # pool processes starting, importing, running tasks
        tag = uuid.uuid4().hex
        out = tmp_path / f"out{k}"
        driver = subprocess.Popen(
            bench_argv("sweep", "run", str(path), "--workers", "2", "--out", str(out)),
            env={**ENV, "PNEUMO_TEST_TAG": tag},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            cwd=ROOT,
        )
        try:
            deadline = time.monotonic() + 120
            while not (out / "sweep.json").exists():
                assert driver.poll() is None and time.monotonic() < deadline, "the sweep did not start"
                time.sleep(0.01)
            time.sleep(delay_s)
            driver.kill()
            driver.wait(10)
            deadline = time.monotonic() + 5.0
            while (alive := _tagged(tag)) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert alive == [], f"{len(alive)} processes outlived the driver killed {delay_s} s in"
        finally:
            for pid in _tagged(tag):
                os.kill(pid, signal.SIGKILL)
