"""A campaign column that calibrates its valves writes the measured registers into its runs; a run the
device fails is tried once more before it counts as failed."""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path
from typing import Any

import pytest

from bench.campaign.errors import CampaignError
from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.progress import ConsoleProgress
from bench.campaign.runner import RUN_ATTEMPTS, ColumnRun, _one_run, run_campaign
from bench.errors import NoAnswer
from bench.recording import RecordStream
from bench.store import RunStore
from emulator.plant.physical_params import PhysicalParams

CALIBRATED = """
[campaign]
name = "cal"
seed = 2
[columns.experiment]
plant = "nonlinear"
calibrate_valves = true
registers = { POSITION_DEADBAND = 0.05 }
[[experiment]]
name = "step"
kind = "position_step"
start_mm = 100.0
target_mm = 130.0
pre_s = 0.5
duration_s = 1.5
settle_s = 1.0
"""


def test_a_calibrated_column_writes_what_it_measured_into_its_runs(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(CALIBRATED)
    spec = load_campaign(path)
    results = ResultsDir.create(tmp_path / "out", spec, None)
    result = asyncio.run(run_campaign(spec, results))
    assert result.failures == []
    document = json.loads((results.root / "calibration-experiment.json").read_text())
    measured = document["registers"]
    # the default plant's slower valve opens after 255 t_on / T counts of a PWM period (40.8 for the
    # default plant): the calibration finds that, within a count, from the force reading alone
    valves = PhysicalParams().valves
    opens_after = 255 * max(valves.opening_delay_1_s, valves.opening_delay_2_s) / valves.pwm_period_s
    assert math.floor(opens_after) <= measured["PWM_DEADZONE"] <= math.ceil(opens_after)
    (run,) = spec.runs()
    with RunStore.open(results.db_path(run)) as store:
        meta = store.runs()[0].metadata
    registers = meta["boards"]["0x10"]["registers"]
    for name, value in measured.items():
        assert registers[name] == pytest.approx(value)
    assert registers["POSITION_DEADBAND"] == pytest.approx(0.05)  # the column's own setting stays
    assert meta["valve_calibration"]["registers"] == measured
    assert "Valve calibration" in result.report.markdown.read_text()


def test_the_linear_plant_has_no_valves_to_calibrate(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(CALIBRATED.replace('plant = "nonlinear"', 'plant = "linear"'))
    with pytest.raises(CampaignError, match="no valves to calibrate") as info:
        load_campaign(path)
    assert info.value.key == "columns.experiment.calibrate_valves"


class _FlakyExecutor:
    """Fails the first ``failures`` runs with NoAnswer, then returns a completed outcome."""

    def __init__(self, failures: int) -> None:
        self.failures = failures
        self.attempts: list[dict[str, Any]] = []

    async def run(self, plan: Any, **kwargs: Any) -> Any:
        self.attempts.append(kwargs["extra_metadata"]["run"])
        if len(self.attempts) <= self.failures:
            raise NoAnswer(0x10, "a write", 8, 1.0)
        return type("Outcome", (), {"status": "aborted", "samples": 0, "lost_samples": 0, "wall_s": 0.0})()


@pytest.mark.parametrize(("failures", "completes"), [(1, True), (RUN_ATTEMPTS, False)])
def test_a_failed_run_is_tried_once_more(tmp_path: Path, failures: int, completes: bool) -> None:
    path = tmp_path / "c.toml"
    path.write_text(CALIBRATED.replace("calibrate_valves = true\n", ""))
    spec = load_campaign(path)
    results = ResultsDir.create(tmp_path / "out", spec, None)
    (run,) = spec.runs()
    executor = _FlakyExecutor(failures)
    failed: list[tuple[str, str]] = []
    progress = ConsoleProgress(1, 1.0)
    outcome = asyncio.run(
        _one_run(
            executor,  # type: ignore[arg-type]
            run,
            ColumnRun(spec.column("experiment"), hardware=False),
            results,
            progress,
            failed,
            RecordStream(),
            spec.name,
        )
    )
    assert [a["attempt"] for a in executor.attempts] == list(range(1, min(failures + 1, RUN_ATTEMPTS) + 1))
    assert (outcome is not None) is completes
    assert (failed == []) is completes
