"""The identification workflow called as a library: options in, a result out, the same files as the command;
usage errors before anything runs; progress reported per run while the board records."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from ident_data_gen import FORCE_A, FORCE_B, arx_record, prbs

from bench.errors import UsageError
from bench.identify.options import Criterion
from bench.workflows.identification import (
    RETRACT_RATIO_GIVEN,
    IdentifyOptions,
    check_options,
    excitation_plans,
    run_identification,
)
from bench.workflows.model_files import load_model
from bench.workflows.session import EmulatorOptions, SessionOptions

pytestmark = pytest.mark.timeout(240)


def _force_csv(path: Path) -> Path:
    rng = np.random.default_rng(3)
    u = prbs(rng, 3000, 20.0, 5) + 60.0
    y = arx_record(FORCE_A, FORCE_B, u - 60.0, 2e-3, rng) + 96.0
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["tick", "pwm", "force_n"])
        writer.writerows([k, u[k], y[k]] for k in range(u.size))
    return path


async def test_a_csv_is_identified_from_options(tmp_path: Path) -> None:
    options = IdentifyOptions(
        model="force",
        from_csv=_force_csv(tmp_path / "rig.csv"),
        input_column="pwm",
        output_column="force_n",
        ts_s=0.01,
        select=Criterion.AIC,
    )
    result = await run_identification(options)
    assert result.model_json == tmp_path / "rig-identify" / "model.json"
    assert result.report.name == "report.md" and result.report.parent == result.model_json.parent
    model = load_model(result.model_json)
    # no detrend given: the one the validation data prefers, recorded with what each one gave
    assert model.extra["selected_by"] == "aic" and model.extra["detrend"] == result.identification.detrend
    assert max(model.extra["detrend_fits"].values()) == pytest.approx(result.identification.chosen.fit_pct)
    summary = result.summary()
    assert summary["structure"] == str(result.identification.chosen.structure) == "3-3-1"
    assert summary["paper_equation"] == "eq (7)" and "retract_ratio" not in summary
    assert json.loads(json.dumps(summary)) == summary


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (IdentifyOptions(), "say which model to identify on the board"),
        (IdentifyOptions(from_csv=Path("x.csv"), input_column="pwm"), "--from-csv needs --output, --ts"),
        (
            IdentifyOptions(
                from_csv=Path("x.csv"),
                input_column="pwm",
                output_column="force_n",
                ts_s=0.01,
                session=SessionOptions(port="loop://"),
            ),
            "exclude each other",
        ),
        (IdentifyOptions(model="force", structures="3-3"), "expected na-nb-nk"),
    ],
)
def test_inconsistent_options_are_refused_before_anything_runs(
    options: IdentifyOptions, message: str
) -> None:
    with pytest.raises(UsageError, match=message):
        check_options(options)


def test_the_validation_plans_are_other_excitations_of_the_same_length() -> None:
    for model in ("position", "force"):
        plans = excitation_plans(IdentifyOptions(model=model, duration_s=8.0), retract_ratio=1.2)
        assert plans.estimation.steps != plans.validation.steps
        assert plans.estimation.device_s == pytest.approx(plans.validation.device_s, rel=0.15)


async def test_progress_is_reported_per_run_while_the_board_records(tmp_path: Path) -> None:
    seen: dict[str, list[tuple[int, int]]] = {}

    def progress(role: str, done: int, total: int) -> None:
        seen.setdefault(role, []).append((done, total))

    options = IdentifyOptions(
        model="position",
        duration_s=3.0,
        retract_ratio=1.1,
        out=tmp_path,
        session=SessionOptions(emulator=EmulatorOptions(plant="linear")),
    )
    result = await run_identification(options, progress)
    assert list(seen) == ["estimation", "validation"]  # the given ratio skips the pilot
    for calls in seen.values():
        done = [d for d, _ in calls]
        assert done == sorted(done) and done[-1] == calls[-1][1] > 0
    assert result.balance is not None and result.balance.source == RETRACT_RATIO_GIVEN
    assert (tmp_path / "ident.db").exists()
    with pytest.raises(UsageError, match="already exists"):
        await run_identification(options)
