"""``identify --model position`` on the emulator's DEFAULT nonlinear plant (docs/plant.md), as a real board
would see it: out of vented chambers (3/2 valves vent both chambers while the rod is held) the first
full-duty stroke lunges, and neither the pilot nor a burst may carry the rod into a soft limit."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pytest

from bench.cli import identify_cmd
from bench.cli.common import EXIT_DEVICE_ERROR
from bench.identify.errors import ExcitationError
from bench.identify.pilot_rates import PilotError
from bench.store import RunStore
from bench.workflows.identification import IdentifyOptions, run_identification
from bench.workflows.session import EmulatorOptions, SessionOptions

pytestmark = pytest.mark.timeout(240)

SHORT_DURATION_S = 8.0
"""Excitation time of each run: two bursts each, enough to fit and validate a model (not to judge it)."""


async def test_position_identification_runs_on_the_default_plant_without_tripping_a_limit(
    tmp_path: Path,
) -> None:
    options = IdentifyOptions(
        model="position",
        duration_s=SHORT_DURATION_S,
        out=tmp_path,
        session=SessionOptions(emulator=EmulatorOptions(plant="nonlinear")),
    )
    result = await run_identification(options)

    fit_pct = float(result.identification.chosen.fit_pct)
    assert math.isfinite(fit_pct)
    assert f"{fit_pct:.2f}" in result.report.read_text()
    assert result.balance is not None and result.balance.pilot is not None  # the pilot measured the ratio

    with RunStore.open(tmp_path / "ident.db") as store:
        runs = store.runs()
        experiments = [run.experiment for run in runs]
        # the pilot, run again at the ratio it measured (its retract rate depends on its retract time)
        pilot_runs = len(result.balance.pilot["runs"])
        assert experiments == ["ident_pilot"] * pilot_runs + ["ident_board_square", "ident_board_square_val"]
        for run in runs:
            assert run.completed, f"run {run.run_id} ({run.experiment}) ended {run.status}"
            registers = run.metadata["boards"]["0x10"]["registers"]
            soft_min_mm, soft_max_mm = registers["SOFT_MIN"], registers["SOFT_MAX"]
            samples = store.samples(run.run_id, 0x10)
            assert samples, f"run {run.run_id} recorded nothing"
            latched = sorted({s.faults for s in samples if s.faults})
            assert not latched, f"run {run.run_id} ({run.experiment}) latched faults {latched}"
            low_mm = min(s.position_mm for s in samples)
            high_mm = max(s.position_mm for s in samples)
            assert soft_min_mm < low_mm and high_mm < soft_max_mm, (
                f"run {run.run_id} ({run.experiment}): rod at {low_mm:.2f}..{high_mm:.2f} mm, "
                f"soft limits {soft_min_mm:g}..{soft_max_mm:g} mm"
            )


def _options(tmp_path: Path, **given: object) -> IdentifyOptions:
    session = SessionOptions(emulator=EmulatorOptions(plant="nonlinear"))
    return IdentifyOptions(
        model="position", duration_s=SHORT_DURATION_S, out=tmp_path, session=session, **given
    )


def _statuses(db_path: Path) -> list[tuple[str, str]]:
    with RunStore.open(db_path) as store:
        return [(run.experiment, run.status) for run in store.runs()]


def test_a_pilot_that_trips_a_soft_limit_is_refused_loudly_and_nothing_runs_after_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the default plant's pilot swings the rod over about 55..130 mm: a soft limit at 110 mm is crossed (in
    # its warm-up burst, before the record window opens)
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    identify_cmd.register(parser.add_subparsers())
    argv = ["identify", "--model", "position", "--reg", "SOFT_MAX=110", "--out", str(tmp_path)]
    args = parser.parse_args(argv)
    assert args.func(args) == EXIT_DEVICE_ERROR
    message = capsys.readouterr().err
    assert "pneumo-bench: error: the pilot run latched SOFT_LIMIT before its record window opened" in message
    assert "soft limits 2..110 mm" in message and "--retract-ratio" in message
    assert not (tmp_path / "ident.db").exists()  # no run got as far as its record, none ran after it


async def test_a_pilot_that_comes_near_a_soft_limit_is_refused(tmp_path: Path) -> None:
    # the pilot's first run swings the rod up to about 131 mm: within 20 mm of a limit at 145 mm
    with pytest.raises(PilotError, match=r"within 20 mm of the soft limits 2\.\.145 mm"):
        await run_identification(_options(tmp_path, registers={"SOFT_MAX": 145.0}))
    assert _statuses(tmp_path / "ident.db") == [("ident_pilot", "completed")]  # no fault, but too close


async def test_a_burst_that_trips_a_soft_limit_is_refused_loudly_before_the_validation_run(
    tmp_path: Path,
) -> None:
    # a retract ratio of 1 on a rod that needs about 1.44 walks each burst up by some 20 mm a period
    tripped = r"the estimation run \(run 1 .*\) latched SOFT_LIMIT at t = .* with the rod at 19\d\.\d mm"
    with pytest.raises(ExcitationError, match=tripped) as err:
        await run_identification(_options(tmp_path, retract_ratio=1.0))
    assert not isinstance(err.value, PilotError)
    assert _statuses(tmp_path / "ident.db") == [("ident_board_square", "failed")]
