"""``pneumo-bench calibrate`` end to end over the real path (the built-in emulator's pty, or a port),
against the nonlinear plant: the opening threshold it writes is the plant's (read from the plant's
parameters here only: the smallest duty whose pulse outlasts the opening delay, above 255 t_on / T_pwm,
which is not a whole count), on the default plant and on one with another opening delay and noisy sensors;
the registers it writes read back from the board and are saved in its store (a reset keeps them); bad
input exits 2 and changes nothing; Ctrl-C leaves the board idle."""

from __future__ import annotations

import math
import signal
import tomllib
from pathlib import Path

import pytest
from calibration_rig import board, calibrate, running_emulator, start_calibrate, strict_json

from bench.cli import main
from bench.sync import SyncBoardClient
from bench.workflows.calibration import load_calibration_registers
from emulator.plant import load_params
from emulator.plant.physical_params import PhysicalParams
from protocol.constants import FIXTURE_ADDRESS, Mode
from protocol.meta import EXIT_INTERRUPTED

COMPENSATION = ("PWM_DEADZONE", "POSITION_KNEE_COMMAND", "POSITION_KNEE_PWM")
DESIGN = ("POSITION_DEADBAND", "FORCE_PWM_DITHER")
WATCHED = ("MODE", "POSITION", *COMPENSATION, *DESIGN, "SOFT_MIN", "SOFT_MAX")

SECOND_PLANT = """kind = "nonlinear"
[valves]
opening_delay_s = 0.0024
pwm_period_s = 0.01
[sensors]
position_noise_counts = 1.0
force_noise_n = 0.3
"""


def true_deadzones(params: PhysicalParams) -> dict[str, float]:
    """The plant's dead zone in PWM counts per direction: a pulse shorter than a valve's opening delay never
    opens it (+PWM pulses chamber 1's valve, extending; -PWM chamber 2's, retracting)."""
    v = params.valves
    return {
        "extend": 255.0 * v.opening_delay_1_s / v.pwm_period_s,
        "retract": 255.0 * v.opening_delay_2_s / v.pwm_period_s,
    }


def _check_measurement(body: dict, true_dz: dict[str, float], noisy: bool = False) -> None:
    zones = body["deadzone"]
    for direction in ("extend", "retract"):
        # the first duty seen open is the first whose pulse outlasts the opening delay (a flicker of one
        # count with noisy sensors)
        first = zones[direction]["first_open_pwm"]
        assert first - math.ceil(true_dz[direction]) in ((-1, 0, 1) if noisy else (0,)), (
            direction,
            zones[direction],
            true_dz,
        )
    assert zones["used_pwm"] == max(zones["extend"]["deadzone_pwm"], zones["retract"]["deadzone_pwm"])
    registers = body["registers"]
    assert set(registers) == set(COMPENSATION)
    # every nonzero command opens both valves
    assert registers["PWM_DEADZONE"] == zones["threshold_pwm"] > max(true_dz.values())
    assert registers["POSITION_KNEE_COMMAND"] == 180
    assert registers["PWM_DEADZONE"] < registers["POSITION_KNEE_PWM"] < 255  # the firmware's valid knee
    assert body["knee"]["reached"] is True
    low, high = body["soft_limits_mm"]
    assert low < body["travel_mm"][0] and body["travel_mm"][1] < high  # never beyond a soft limit
    for point in body["speed"]["points"]:
        assert point["extend_mm_s"] > 0.0 and point["retract_mm_s"] > 0.0


def test_on_the_builtin_emulator_the_dead_zone_is_the_plants(tmp_path: Path) -> None:
    out = tmp_path / "cal.toml"
    true_dz = true_deadzones(PhysicalParams())
    assert true_dz == pytest.approx({"extend": 40.8, "retract": 40.8})
    # the commissioning's grid above the dead zone (emulator/commissioning.py), so the knees compare
    duties = [math.floor(max(true_dz.values())) + d for d in (3, 6, 10, 20)] + [255]
    done = calibrate("--duties", ",".join(map(str, duties)), "--no-write", "--json", "--out", str(out))
    assert done.returncode == 0, done.stderr
    body = strict_json(done.stdout)
    _check_measurement(body, true_dz)
    assert body["written"] is False and body["read_back"] is None
    assert [p["duty_pwm"] for p in body["speed"]["points"]] == duties
    # the meter-out plant: nearly half the full-PWM speed or more a few counts above the dead zone (eq 6 is
    # linear in the duty: a fifth of it there), the knee within 40 counts of it
    points = {p["duty_pwm"]: p for p in body["speed"]["points"]}
    assert points[duties[0]]["extend_mm_s"] > 0.45 * points[255]["extend_mm_s"]
    assert body["knee"]["bracket_pwm"][1] <= body["registers"]["PWM_DEADZONE"] + 40
    saved = tomllib.loads(out.read_text())
    assert saved["registers"] == body["registers"] and saved["deadzone"] == body["deadzone"]
    assert load_calibration_registers(out) == body["registers"]
    assert "dead zone extending: duty 16 closed" in done.stderr and "8/10 speed" in done.stderr
    _check_commissioned(body)


def _check_commissioned(body: dict) -> None:
    """The emulator's board came up as this calibration leaves a board: the commissioning measured the same
    threshold on its twin of the plant, and the knee within a count (emulator/commissioning.py)."""
    before, measured = body["registers_before"], body["registers"]
    assert before["PWM_DEADZONE"] == measured["PWM_DEADZONE"]
    assert before["POSITION_KNEE_COMMAND"] == measured["POSITION_KNEE_COMMAND"] == 180
    assert abs(before["POSITION_KNEE_PWM"] - measured["POSITION_KNEE_PWM"]) <= 1
    assert body["left_unchanged"] == {"POSITION_DEADBAND": 0.05, "FORCE_PWM_DITHER": 1}


@pytest.fixture(scope="module")
def second_plant(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("plant") / "slow_valves.toml"
    path.write_text(SECOND_PLANT)
    return path


def test_on_another_plant_the_registers_written_read_back_from_the_board(
    tmp_path: Path, second_plant: Path
) -> None:
    params = load_params(second_plant)
    true_dz = true_deadzones(params)
    assert true_dz == pytest.approx({"extend": 61.2, "retract": 61.2})
    with running_emulator(second_plant) as port:
        # the board's compensation off, not saved: the calibration writes and saves its own
        off = {"PWM_DEADZONE": 0.0, "POSITION_KNEE_COMMAND": 0.0, "POSITION_KNEE_PWM": 0.0}
        before = board(port, (*WATCHED, "NV_SAVES"), {**off, "POSITION_DEADBAND": 0.1, "FORCE_PWM_DITHER": 0})
        out = tmp_path / "cal.json"
        done = calibrate("--port", port, "--duties", "64,68,72,80,255", "--json", "--out", str(out))
        assert done.returncode == 0, done.stderr
        after = board(port, (*WATCHED, "NV_SAVES"))
        reset = _reset_and_read(port)
    body = strict_json(done.stdout)
    _check_measurement(body, true_dz, noisy=True)
    assert body["written"] is True and body["saved"] is True
    assert {k: after[k] for k in COMPENSATION} == body["registers"] == body["read_back"]
    assert before["PWM_DEADZONE"] == 0 and body["registers_before"]["PWM_DEADZONE"] == 0
    # saved in the board's store: one more save, and a reset keeps them (the design choices too)
    assert after["NV_SAVES"] == before["NV_SAVES"] + 1 == body["nv_saves"]
    assert {k: reset[k] for k in COMPENSATION} == body["registers"]
    # the design choices are the user's: read, reported, left as they were
    assert {k: after[k] for k in DESIGN} == {k: before[k] for k in DESIGN} == body["left_unchanged"]
    assert after["MODE"] == int(Mode.IDLE)
    assert strict_json(out.read_text())["registers"] == body["registers"]


def _reset_and_read(port: str) -> dict:
    """The fixture's RESET of board 0x10 (as before every run), then the board's registers."""
    with SyncBoardClient(port) as client:
        client.write(FIXTURE_ADDRESS, {"RESET": 1})
        return client.read(0x10, list(WATCHED))


@pytest.mark.parametrize("opening_delay_s", [0.00198])
def test_the_threshold_written_is_the_smallest_duty_that_moves_the_rod(
    tmp_path: Path, opening_delay_s: float
) -> None:
    # a plant whose threshold 255 t_on / T_pwm is not a whole count (50.49 counts, both valves; the default
    # plant's 40.8 and the second plant's 61.2 are measured above)
    plant = tmp_path / "plant.toml"
    plant.write_text(
        f'kind = "nonlinear"\n[valves]\nopening_delay_s = {opening_delay_s}\npwm_period_s = 0.01\n'
    )
    true_dz = true_deadzones(load_params(plant))["extend"]
    assert true_dz != round(true_dz)
    with running_emulator(plant) as port:
        closed = math.floor(true_dz)  # the commissioning's duties: calibrate's grid above the dead zone
        duties = ",".join(str(closed + d) for d in (3, 6, 10, 15, 20, 30)) + ",255"
        done = calibrate("--port", port, "--duties", duties, "--json", "--out", str(tmp_path / "cal.json"))
        assert done.returncode == 0, done.stderr
        body = strict_json(done.stdout)
        dz = int(body["registers"]["PWM_DEADZONE"])
        assert dz == math.ceil(true_dz)
        _check_commissioned(body)
        # on the board: the threshold moves the rod both ways from rest, one count less does not
        for direction in (1, -1):
            assert _moves(port, direction * dz) and not _moves(port, direction * (dz - 1))


def _moves(port: str, duty: int) -> bool:
    """Whether ``duty`` held for 0.5 s from rest (the fixture's reset: vented, mid-stroke) moves the rod by
    more than 0.1 mm in its direction."""
    with SyncBoardClient(port) as client:
        client.write(FIXTURE_ADDRESS, {"RESET": 1})
        client.configure_stream(1, [0x10])
        client.claim([0x10])
        start = client.read(0x10, ["POSITION"])["POSITION"]
        client.write(0x10, {"PWM_OPEN_LOOP": duty, "MODE": int(Mode.OPEN_LOOP)})
        samples = client.collect(0x10, 50)
        client.write(0x10, {"MODE": int(Mode.IDLE)})
        client.release()
    return max((s.position_mm - start) * (1 if duty > 0 else -1) for s in samples) > 0.1


@pytest.fixture(scope="module")
def port() -> str:
    with running_emulator() as pty:
        yield pty  # type: ignore[misc]


def _main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    """The command in this process (exit code, stderr): quicker than a subprocess for what ends early."""
    try:
        code = main(["calibrate", *args])
    except SystemExit as exc:  # argparse refuses a bad flag value this way
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [(("--model", "{force}"), "is a force model"), (("--model", "{garbage}"), "not valid TOML"),
     (("--model", "{absent}"), "not found"), (("--out", "{tmp}/cal.yaml"), "must end in .toml or .json"),
     (("--duties", "0,300"), "duties must be 1..255"), (("--knee-command", "255"), "1..254")],
)  # fmt: skip
def test_bad_input_exits_2_before_touching_the_board(
    tmp_path: Path, port: str, capsys: pytest.CaptureFixture[str], args: tuple[str, ...], message: str
) -> None:
    force = tmp_path / "force.json"
    force.write_text(
        '{"format": "pneumo-hil/arx-model", "na": 1, "nb": 1, "nk": 1, "a": [-0.9], "b": [1.0], "ts": 0.01,'
        ' "fit_pct": 90.0, "fpe": 0.1, "output": "force_n", "output_unit": "N"}'
    )
    (tmp_path / "garbage.toml").write_text("[gains")
    paths = {"force": str(force), "garbage": str(tmp_path / "garbage.toml"),
             "absent": str(tmp_path / "x.json"), "tmp": str(tmp_path)}  # fmt: skip
    argv = [a.format(**paths) for a in args]
    before = board(port, WATCHED)
    # checked before connecting: a port that does not exist is never opened (that would be exit 1)
    code, err = _main(capsys, "--port", str(tmp_path / "no-such-tty"), *argv)
    assert code == 2 and message in err, err
    code, err = _main(capsys, "--port", port, *argv)
    assert code == 2 and message in err, err
    assert board(port, WATCHED) == before  # nothing written, not a tick run
    assert not list(tmp_path.glob("cal.*"))


def test_a_board_in_use_or_soft_limits_too_narrow_are_refused_before_anything_moves(
    port: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = board(port, WATCHED, {"POSITION_SETPOINT": 100.0, "MODE": int(Mode.POSITION), "WATCHDOG_MS": 0})
    code, err = _main(capsys, "--port", port, "--no-write")
    assert code == 2 and "position mode" in err, err
    assert board(port, WATCHED) == before
    narrow = board(port, WATCHED, {"MODE": int(Mode.IDLE), "SOFT_MIN": 50.0, "SOFT_MAX": 150.0})
    code, err = _main(capsys, "--port", port)
    assert code == 2 and "widen them" in err, err
    assert board(port, WATCHED) == narrow
    board(port, WATCHED, {"SOFT_MIN": 2.0, "SOFT_MAX": 198.0, "WATCHDOG_MS": 500})


def test_ctrl_c_leaves_the_board_idle(tmp_path: Path, port: str) -> None:
    out = tmp_path / "cal.toml"
    before = board(port, WATCHED, {"PWM_DEADZONE": 0.0, "POSITION_KNEE_COMMAND": 0.0})
    process = start_calibrate("--port", port, "--duties", "45,50,60,70,80,255", "--out", str(out))
    assert process.stderr is not None
    seen = []
    for line in process.stderr:
        seen.append(line)
        if "speed extending" in line:  # the board is in open loop, between strokes
            break
    assert seen and "speed extending" in seen[-1], "".join(seen)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == EXIT_INTERRUPTED
    state = board(port, WATCHED)
    assert state["MODE"] == int(Mode.IDLE)
    assert {k: state[k] for k in COMPENSATION} == {k: before[k] for k in COMPENSATION}  # nothing written
    assert not out.exists()
