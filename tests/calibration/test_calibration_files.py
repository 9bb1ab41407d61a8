"""The calibration file (bench.calibration.document, bench.workflows.calibration): strict JSON, TOML that
reads back the same, the registers a campaign or ``set`` applies from it; and the model files the knee
rule reads (model.json of identify, a campaign's [gains.position])."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import pytest

from bench.calibration import (
    CalibrationFileError,
    DeadZone,
    DeadZones,
    ModelError,
    ProbeResult,
    SpeedCurve,
    SpeedPoint,
    StrokeMissed,
    StrokeSpeed,
    ValveCalibration,
    eq6_model,
    knee_from_speed_curve,
)
from bench.calibration.document import calibration_document, json_text, registers_from_document, toml_text
from bench.errors import UsageError
from bench.identify.model_file import ModelFile
from bench.identify.paper import paper_model
from bench.workflows.calibration import (
    check_output_path,
    load_calibration_registers,
    load_velocity_model,
    save_calibration,
)
from bench.workflows.model_files import save_model

ROOT = Path(__file__).resolve().parents[2]


def _calibration(missed: bool = False) -> ValveCalibration:
    probes = tuple(
        ProbeResult(1, d, d > 40, 1.35 if d > 40 else 0.0, 0.0, 0.5) for d in (16, 32, 64, 48, 40, 41)
    )
    extend = DeadZone(1, 40, 41, probes)
    retract = DeadZone(-1, 39, 40, ())
    ext = StrokeSpeed(1, 45, 84.71853, 36, 0.0336, (98.0, 128.0), (84.05, math.nan))
    ret: StrokeSpeed | StrokeMissed = (
        StrokeMissed(-1, 45, "stalled at 30.00 mm")
        if missed
        else StrokeSpeed(-1, 45, 130.6, 23, 0.06, (72.0, 102.0), (128.5, 132.4))
    )
    fast = (StrokeSpeed(1, 255, 152.7, 20, 0.005, (98.0, 128.0), (152.6, 152.9)),
            StrokeSpeed(-1, 255, 141.1, 21, 0.003, (72.0, 102.0), (141.0, 141.1)))  # fmt: skip
    curve = SpeedCurve((SpeedPoint(45, ext, ret), SpeedPoint(255, *fast)), skipped_pwm=(30,))
    model = eq6_model()
    knee = knee_from_speed_curve(
        curve.measured(), deadzone_pwm=40, speed_gain_mm_s_per_pwm=model.speed_gain_mm_s_per_pwm
    )
    return ValveCalibration(
        board=0x10,
        deadzone=DeadZones(extend, retract),
        speed=curve,
        knee=knee,
        model=model,
        soft_limits_mm=(2.0, 198.0),
        windows_mm=((98.0, 128.0), (72.0, 102.0)),
        device_s=80.19,
        travel_mm=(22.26, 180.79),
        registers_before={"PWM_DEADZONE": 0, "POSITION_KNEE_COMMAND": 0, "POSITION_KNEE_PWM": 0,
                          "POSITION_DEADBAND": 0.05, "FORCE_PWM_DITHER": 1},
    )  # fmt: skip


def _no_nan(value: str) -> Any:
    raise AssertionError(f"not strict JSON: {value}")


def test_the_registers_are_the_measured_ones_and_the_design_choices_are_left_alone() -> None:
    cal = _calibration()
    assert cal.deadzone.used_pwm == 40  # the larger dead zone of 40 and 39
    # PWM_DEADZONE is the opening threshold, the larger first opening duty: every nonzero command opens
    assert cal.deadzone.threshold_pwm == 41
    assert cal.registers() == {
        "PWM_DEADZONE": 41,
        "POSITION_KNEE_COMMAND": 180,
        "POSITION_KNEE_PWM": cal.knee.pwm,
    }
    assert cal.left_unchanged() == {"POSITION_DEADBAND": 0.05, "FORCE_PWM_DITHER": 1}


def test_the_document_is_strict_json_and_toml_reads_back_the_same() -> None:
    cal = _calibration(missed=True)
    doc = calibration_document(cal, created_utc="2026-01-01T00:00:00+00:00", package_version="0.1.0")
    text = json_text(doc)
    body = json.loads(text, parse_constant=_no_nan)
    assert body["registers"] == cal.registers()
    assert (
        body["deadzone"]["extend"]["deadzone_pwm"] == 40 and body["deadzone"]["retract"]["deadzone_pwm"] == 39
    )
    first = body["speed"]["points"][0]
    assert first["extend_mm_s"] == 84.72 and first["extend_halves_mm_s"] == [84.05, None]
    assert first["retract_mm_s"] is None and first["retract_missed"] == "stalled at 30.00 mm"
    assert first["mean_mm_s"] is None
    assert body["model"]["a"] == [-1.932, 1.09, -0.1577]  # as the paper prints eq 6, not the fixed point's
    toml_body = tomllib.loads(toml_text(doc, "a comment\nover two lines"))
    assert toml_body["registers"] == body["registers"]
    assert toml_body["speed"]["points"][0]["retract_missed"] == "stalled at 30.00 mm"
    assert "retract_mm_s" not in toml_body["speed"]["points"][0]  # TOML has no null: left out
    assert toml_body["speed"]["points"][1] == body["speed"]["points"][1]
    assert toml_body["deadzone"] == body["deadzone"]
    assert toml_body["knee"] == {k: v for k, v in body["knee"].items() if v is not None}


def test_a_saved_file_gives_back_its_registers(tmp_path: Path) -> None:
    doc = calibration_document(_calibration())
    for name in ("cal.toml", "sub/cal.json"):
        path = save_calibration(tmp_path / name, doc)
        assert load_calibration_registers(path) == _calibration().registers()


@pytest.mark.parametrize(
    ("change", "match"),
    [({"format": "x"}, "not a valve calibration"), ({"format_version": 2}, "format_version"),
     ({"registers": {"PWM_DEADZONE": 40}}, "exactly"),
     ({"registers": {"PWM_DEADZONE": 300, "POSITION_KNEE_COMMAND": 180, "POSITION_KNEE_PWM": 47}}, "outside"),
     ({"registers": {"PWM_DEADZONE": "40", "POSITION_KNEE_COMMAND": 180, "POSITION_KNEE_PWM": 47}},
      "a number")],
)  # fmt: skip
def test_a_file_that_is_not_a_calibration_is_refused(change: dict[str, Any], match: str) -> None:
    doc = {**calibration_document(_calibration()), **change}
    with pytest.raises(CalibrationFileError, match=match):
        registers_from_document(doc, "cal.toml")


def test_unreadable_calibration_files_are_usage_errors(tmp_path: Path) -> None:
    with pytest.raises(CalibrationFileError, match="not found"):
        load_calibration_registers(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("registers = {")
    with pytest.raises(CalibrationFileError, match="cannot be read"):
        load_calibration_registers(bad)
    assert issubclass(CalibrationFileError, UsageError)


def test_output_paths_need_a_known_suffix(tmp_path: Path) -> None:
    assert check_output_path(tmp_path / "x.TOML").suffix == ".TOML"
    with pytest.raises(UsageError, match=r"must end in \.toml or \.json"):
        check_output_path(tmp_path / "x.yaml")
    (tmp_path / "d.json").mkdir()
    with pytest.raises(UsageError, match="is a directory"):
        check_output_path(tmp_path / "d.json")


def _model_json(tmp_path: Path, kind: str) -> Path:
    arx = paper_model(kind)
    output, unit = ("position_mm", "mm") if kind == "position" else ("force_n", "N")
    model = ModelFile(3, 3, 1, tuple(arx.a), tuple(arx.b), 0.01, 95.0, 1e-4, output=output, output_unit=unit)
    return save_model(tmp_path / f"{kind}.json", model)


def test_an_identified_position_model_and_a_campaigns_bank_give_eq6s_gain(tmp_path: Path) -> None:
    gain = eq6_model().speed_gain_mm_s_per_pwm
    from_json = load_velocity_model(_model_json(tmp_path, "position"))
    assert from_json.speed_gain_mm_s_per_pwm == pytest.approx(gain)
    assert "position.json" in from_json.source
    from_campaign = load_velocity_model(ROOT / "bench" / "campaigns" / "paper.toml")
    assert from_campaign.speed_gain_mm_s_per_pwm == pytest.approx(gain)
    assert "[gains.position]" in from_campaign.source


def test_bad_model_files_are_refused_with_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="is a force model"):
        load_velocity_model(_model_json(tmp_path, "force"))
    with pytest.raises(ModelError, match="not found"):
        load_velocity_model(tmp_path / "absent.json")
    with pytest.raises(ModelError, match="not found"):
        load_velocity_model(tmp_path / "absent.toml")
    (tmp_path / "garbage.json").write_text("{")
    with pytest.raises(ModelError, match="not valid JSON"):
        load_velocity_model(tmp_path / "garbage.json")
    (tmp_path / "garbage.toml").write_text("[gains")
    with pytest.raises(ModelError, match="not valid TOML"):
        load_velocity_model(tmp_path / "garbage.toml")
    (tmp_path / "nobank.toml").write_text("[gains.force]\na = [0.5]\nb = [1.0]\n")
    with pytest.raises(ModelError, match=r"no \[gains.position\]"):
        load_velocity_model(tmp_path / "nobank.toml")
    (tmp_path / "words.toml").write_text('[gains.position]\na = ["x"]\nb = [1.0]\n')
    with pytest.raises(ModelError, match="must be numbers"):
        load_velocity_model(tmp_path / "words.toml")
    (tmp_path / "lag.toml").write_text("[gains.position]\na = [-0.5]\nb = [1.0]\n")  # no integrator
    with pytest.raises(ModelError, match="near-integrating"):
        load_velocity_model(tmp_path / "lag.toml")
    with pytest.raises(ModelError, match=r"expected a \.json"):
        load_velocity_model(tmp_path / "model.yaml")


def test_the_commands_report_names_missed_strokes_and_an_unreached_knee(tmp_path: Path) -> None:
    import dataclasses

    from bench.cli.calibrate_cmd import result_json, result_lines
    from bench.workflows.calibration import CalibrateResult

    cal = _calibration(missed=True)
    unreached = dataclasses.replace(cal, knee=dataclasses.replace(cal.knee, reached=False, bracket_pwm=None))
    doc = calibration_document(unreached)
    result = CalibrateResult(unreached, None, tmp_path / "cal.toml", doc)
    text = "\n".join(result_lines(result))
    assert "retracting at 45: stalled at 30.00 mm" in text
    assert "never reached" in text and "not written (--no-write)" in text
    assert "POSITION_DEADBAND 0.05 mm, FORCE_PWM_DITHER 1" in text
    assert (
        "dead zone: extending 40 (first opening duty 41), retracting 39 (first opening duty 40); "
        "opening threshold used 41" in text
    )
    written = CalibrateResult(cal, cal.registers(), tmp_path / "cal.toml", calibration_document(cal))
    assert "read back PWM_DEADZONE=41" in "\n".join(result_lines(written))
    body = json.loads(json.dumps(result_json(written), allow_nan=False))
    assert body["read_back"] == cal.registers() and body["path"].endswith("cal.toml")
