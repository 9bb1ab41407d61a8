"""One test per finding of the new-user walk-through of the bench (as a controls researcher meets it): each
runs the commands the way the finding was met and checks what a user sees now.

1 set is held while it runs; 2 any writable register by name; 3 design never crashes; 4 identify chooses the
detrend, shows progress, refuses a fit below 0 %; 5 the campaigns ship with the package; 6 a second client is
refused and costs the first nothing; 7 scripting conventions; 8 a user's own cylinder; 9 serial ports;
10 the Python API (tests/cli/test_python_api_doc.py runs docs/python-api.md).
"""

from __future__ import annotations

import csv
import json
import math
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import ROOT, Cli, RunningEmulator, cli_env, json_lines, start_emulator, stop_emulator

sys.path.insert(0, str(ROOT / "tests" / "identify"))
from ident_data_gen import FORCE_A, FORCE_B, POSITION_A, POSITION_B, arx_record, prbs

pytestmark = pytest.mark.timeout(600)

TINY_CAMPAIGN = """
[campaign]
name = "tiny"
description = "short position steps on the linear plant"
board = 0x10
seed = 1

[columns.simulation]
plant = "linear"
registers = { PWM_DEADZONE = 0, FORCE_LIMIT = 0 }
{plant_params}
[device]
CONTROL_LAW = "offset_free"

[gains.position]
a = [-1.932, 1.09, -0.1577]
b = [0.001269, 0.0004517, -0.0003498]
psi = 0.95
n = 2
observer_poles = [0.05, 0.04, 0.001]

[[experiment]]
name = "position_step"
kind = "position_step"
repeats = {repeats}
start_mm = 100.0
target_mm = 110.0
pre_s = 0.5
duration_s = 1.5
"""


def tiny_campaign(folder: Path, *, repeats: int = 1, plant_params: str = "") -> Path:
    path = folder / "tiny.toml"
    line = f"plant_params = {plant_params}\n" if plant_params else ""
    path.write_text(TINY_CAMPAIGN.replace("{repeats}", str(repeats)).replace("{plant_params}", line))
    return path


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(columns))
        writer.writerows(zip(*columns.values(), strict=True))
    return path


def position_record(shift: float = 0.0) -> dict[str, np.ndarray]:
    """Eq (6) under balanced +-255 square-wave periods with an input bias of 20 (the extend/retract
    asymmetry), from 100 mm, + ``shift`` on the output."""
    rng = np.random.default_rng(5)
    bias = 20.0
    extend = 30
    retract = round(extend * (255 + bias) / (255 - bias))
    u = np.tile(np.concatenate([np.full(extend, 255.0), np.full(retract, -255.0)]), 40)[:3000]
    y = arx_record(POSITION_A, POSITION_B, u - bias, 2e-3, rng) + 100.0 + shift
    return {"tick": np.arange(u.size), "pwm": u, "position_mm": y}


def force_record(shift: float = 0.0) -> dict[str, np.ndarray]:
    """Eq (7) under a PRBS of 65 +- 20 PWM around 40 N, + ``shift`` on the output."""
    rng = np.random.default_rng(7)
    u = prbs(rng, 3000, 20.0, 5) + 65.0
    y = arx_record(FORCE_A, FORCE_B, u - 65.0, 2e-2, rng) + 40.0 + shift
    return {"tick": np.arange(u.size), "pwm": u, "force_n": y}


# --- 1: set is undone at once ------------------------------------------------------------------------------
def test_1_set_holds_the_board_while_it_runs_and_puts_it_idle_at_ctrl_c(
    cli: Cli, emulator: RunningEmulator
) -> None:
    args = (
        "set",
        "--port",
        emulator.port,
        "--mode",
        "compliance",
        "--target-mm",
        "110",
        "--ks",
        "0.5",
        "--json",
    )
    process = cli.start("bench", *args)
    assert process.stdout is not None
    first = process.stdout.readline()  # the write is done and read back: the board is held from here
    time.sleep(2.0)
    assert process.poll() is None, process.communicate()[1]
    out, err = cli.interrupt(process)
    assert process.returncode == 0, err
    lines = json_lines(first + out)
    assert lines[0]["registers"]["MODE"] == "compliance"
    states = [line["state"] for line in lines[1:] if "state" in line]
    assert states and all(s["mode"] == "compliance" and not s["faults"] for s in states)
    watchdog_ticks = math.ceil(lines[0]["registers"]["WATCHDOG_MS"] / 10)
    assert states[-1]["tick"] - states[0]["tick"] > 2 * watchdog_ticks  # held well past its watchdog
    assert "is idle" in err
    (board,) = json.loads(cli.bench("info", "--port", emulator.port, "--board", "0x10", "--json").stdout)[
        "boards"
    ]
    assert board["mode"] == "idle" and board["faults"] == []  # idle by set, not by the watchdog


def test_1_set_for_seconds_ends_by_itself_with_the_board_idle(cli: Cli, emulator: RunningEmulator) -> None:
    out = cli.bench(
        "set", "--port", emulator.port, "--mode", "position", "--setpoint-mm", "110", "--for", "1"
    )
    assert out.returncode == 0, out.stderr
    assert "holding board 0x10 for 1 s" in out.stderr and "board 0x10 is idle" in out.stderr
    (board,) = json.loads(cli.bench("info", "--port", emulator.port, "--board", "0x10", "--json").stdout)[
        "boards"
    ]
    assert board["mode"] == "idle" and board["faults"] == []


def test_1_the_python_client_keeps_a_claimed_board_running_and_lets_it_go() -> None:
    from bench.sync import SyncBoardClient

    with SyncBoardClient(plant="linear") as board:  # lockstep: device time is what the client grants
        board.write(0x10, {"FORCE_LIMIT": 0, "PWM_DEADZONE": 0})
        board.claim([0x10])
        board.configure_stream(1, [0x10])
        board.write(0x10, {"POSITION_SETPOINT": 110.0, "MODE": 2})
        held = board.collect(0x10, 300)  # 3 s: six watchdog periods
        assert {s.mode for s in held} == {2} and all(s.faults == 0 for s in held)
        board.release()
        board.run_until_tick(board.device_tick() + 100)  # 1 s with nobody feeding it
        state = board.read_raw(0x10, ["MODE", "FAULTS"])
    assert state["MODE"] == 0 and state["FAULTS"] & 0x01  # FaultBit.WATCHDOG


def test_1_set_on_the_builtin_emulator_says_so(cli: Cli) -> None:
    out = cli.bench("set", "--reg", "PWM_DEADZONE=41")
    assert out.returncode == 0, out.stderr
    assert "no --port: this drives a built-in emulator" in out.stderr


# --- 2: no command could write the valve-handling registers ------------------------------------------------
def test_2_set_writes_any_writable_register_by_name(cli: Cli, emulator: RunningEmulator) -> None:
    regs = ("PWM_DEADZONE=41", "POSITION_KNEE_COMMAND=180", "POSITION_KNEE_PWM=86", "POSITION_DEADBAND=0.05")
    out = cli.bench("set", "--port", emulator.port, *(x for r in regs for x in ("--reg", r)), "--json")
    assert out.returncode == 0, out.stderr
    written, summary = json_lines(out.stdout)  # the board stays idle: written at once, nothing held
    read = written["registers"]
    assert read["PWM_DEADZONE"] == 41 and read["POSITION_KNEE_COMMAND"] == 180
    assert read["POSITION_DEADBAND"] == pytest.approx(0.05) and read["MODE"] == "idle"
    assert summary["summary"]["states"] == 0 and summary["summary"]["left_idle"] is True
    enum = cli.bench("set", "--port", emulator.port, "--reg", "CONTROL_LAW=paper", "--json")
    assert json_lines(enum.stdout)[0]["registers"]["CONTROL_LAW"] == 0


def test_2_an_out_of_range_register_is_refused_with_the_tables_message(cli: Cli) -> None:
    from protocol.registers import by_name

    deadzone = by_name("PWM_DEADZONE")
    out = cli.bench("set", "--reg", "PWM_DEADZONE=300")
    assert out.returncode == 2
    assert (
        "PWM_DEADZONE = 300.0" in out.stderr
        and f"outside [0, {deadzone.maximum * deadzone.scale:g}]" in out.stderr
    )
    unknown = cli.bench("set", "--reg", "NOT_A_REGISTER=1")
    assert unknown.returncode == 2 and "no register named 'NOT_A_REGISTER'" in unknown.stderr
    read_only = cli.bench("set", "--reg", "POSITION=10")
    assert read_only.returncode == 2 and "read-only" in read_only.stderr


# --- 3: design crashed in its default mode --------------------------------------------------------------
CSV_RECORDS: dict[str, tuple[dict[str, np.ndarray], str]] = {
    "position": (position_record(), "position_mm"),
    "position-offset": (position_record(shift=50.0), "position_mm"),
    "force": (force_record(), "force_n"),
    "force-offset": (force_record(shift=30.0), "force_n"),
}
"""Records identified from CSV by name: (columns, output column)."""
Identified = Callable[[str], tuple[subprocess.CompletedProcess[str], Path]]
"""``identified_from_csv(name)``: the finished ``identify --from-csv`` command and its --out folder."""


@pytest.fixture(scope="module")
def identified_from_csv(tmp_path_factory: pytest.TempPathFactory) -> Identified:
    """``identify --from-csv RECORD ... --json`` of a record of CSV_RECORDS, run once per record for the
    module (the design tests design from the position model, test 4 reads its summary): (the finished
    command, its --out folder)."""
    folder = tmp_path_factory.mktemp("from-csv")
    (folder / "runtime").mkdir()
    cli = Cli(cli_env(folder / "runtime"), folder)
    done: dict[str, tuple[subprocess.CompletedProcess[str], Path]] = {}

    def identify(name: str) -> tuple[subprocess.CompletedProcess[str], Path]:
        if name not in done:
            record, output = CSV_RECORDS[name]
            path = write_csv(folder / f"{name}.csv", record)
            args = ("identify", "--from-csv", str(path), "--input", "pwm", "--output", output, "--ts", "0.01")
            done[name] = (cli.bench(*args, "--out", str(folder / name), "--json"), folder / name)
        return done[name]

    return identify


@pytest.fixture(scope="module")
def position_model(identified_from_csv: Identified) -> Path:
    """The position model of the design tests (each writes its design beside it and reads it back before the
    next command)."""
    out, folder = identified_from_csv("position")
    assert out.returncode == 0, out.stderr
    return folder / "model.json"


def test_3_design_searches_n_without_crashing_and_its_json_is_strict(cli: Cli, position_model: Path) -> None:
    args = ("design", str(position_model), "--psi", "0.95", "--observer-poles", "0.05,0.04,0.001")
    out = cli.bench(*args, "--json")
    assert out.returncode == 0, out.stderr
    (body,) = json_lines(out.stdout)
    assert body["horizon_search"] and body["n"] == body["horizon_search_chosen"]
    report = (position_model.parent / "design.md").read_text()
    assert "Coincidence point search" in report
    unstable = [row for row in body["horizon_search"] if not row["stable"]]
    for row in unstable:  # an unstable candidate has no time constant: null in JSON, inf in the report
        assert f"| {row['n']} |" in report
    assert json.loads((position_model.parent / "design.json").read_text(), parse_constant=float) is not None


def test_3_design_of_a_campaign_file_or_bad_poles_says_what_is_wrong(cli: Cli, position_model: Path) -> None:
    campaign = ROOT / "bench" / "campaigns" / "paper.toml"
    out = cli.bench("design", str(campaign), "--psi", "0.95", "--observer-poles", "0.05,0.04,0.001")
    assert out.returncode == 2 and "is not a model file" in out.stderr and "not found" not in out.stderr
    poles = cli.bench(
        "design", str(position_model), "--psi", "0.95", "--n", "2", "--observer-poles", "1.2,0.04,0.001"
    )
    assert poles.returncode == 2 and "observer poles 1.2 are not inside the unit circle" in poles.stderr
    assert "np." not in poles.stderr
    law = cli.bench(
        "design", str(position_model), "--psi", "0.95", "--n", "2", "--observer-poles", "0.05,0.04,0.001",
        "--law", "offset-free",
    )  # fmt: skip
    assert law.returncode == 0, law.stderr


# --- 4: identify --from-csv gave a negative fit, identify showed no progress -----------------------------
@pytest.mark.parametrize("name", list(CSV_RECORDS))
def test_4_identify_from_csv_chooses_the_detrend_the_model_needs(
    identified_from_csv: Identified, name: str
) -> None:
    out, _ = identified_from_csv(name)
    assert out.returncode == 0, out.stderr
    (summary,) = json_lines(out.stdout)
    assert summary["fit_pct"] > 95, summary
    fits = summary["detrend_fits"]
    assert set(fits) == {"none", "initial", "mean", "bias"}
    assert summary["fit_pct"] == pytest.approx(fits[summary["detrend"]])
    assert summary["fit_pct"] >= max(fits.values()) - 1.0  # the usual one kept only when as good


def test_4_a_fit_below_zero_is_refused_with_what_to_try(cli: Cli, tmp_path: Path) -> None:
    path = write_csv(tmp_path / "record.csv", position_record())
    args = ("identify", "--from-csv", str(path), "--input", "pwm", "--output", "position_mm", "--ts", "0.01")
    out = cli.bench(*args, "--detrend", "mean", "--out", str(tmp_path / "fit"))
    assert out.returncode == 2
    assert "no usable model" in out.stderr and "nothing was written" in out.stderr
    assert "--detrend" in out.stderr and "--structures" in out.stderr
    assert not (tmp_path / "fit" / "model.json").exists()


def test_4_identify_on_a_board_shows_its_progress(cli: Cli, tmp_path: Path) -> None:
    out = cli.bench("identify", "--model", "force", "--duration-s", "5", "--out", str(tmp_path / "force"))
    assert out.returncode == 0, out.stderr
    for role in ("estimation", "validation"):
        assert f"identify: {role} run 0 %" in out.stderr and f"identify: {role} run 100 %" in out.stderr


# --- 5: the paper campaign was not installed ---------------------------------------------------------------
def test_5_the_campaigns_are_in_the_package_and_found_by_name_from_any_folder(cli: Cli) -> None:
    # installed and run by name from a temporary folder: tests/cli/test_readme.py
    listed = json.loads(cli.bench("campaign", "list", "--json").stdout)["campaigns"]
    assert Path(listed["paper"]["file"]) == ROOT / "bench" / "campaigns" / "paper.toml"
    assert listed["paper"]["description"]
    assert cli.bench("campaign", "check", "paper").returncode == 0  # cwd: an empty folder
    missing = cli.bench("campaign", "check", "no-such-campaign")
    assert missing.returncode == 2 and "built-in: paper" in missing.stderr


# --- 6: a second client cost the first samples ------------------------------------------------------------
def test_6_a_second_client_reads_beside_the_monitor_and_the_monitor_loses_nothing(
    cli: Cli, emulator: RunningEmulator
) -> None:
    monitor = cli.start("bench", "monitor", "--port", emulator.port, "--period", "1", "--json")
    time.sleep(1.5)
    second = cli.bench("info", "--port", emulator.port)  # both only watch: neither takes the boards
    assert second.returncode == 0 and "board    0x10" in second.stderr + second.stdout, second.stderr
    time.sleep(0.5)
    out, err = cli.interrupt(monitor)
    assert monitor.returncode == 0, err
    summary = json_lines(out)[-1]["summary"]
    assert summary["samples"] > 50 and summary["link_lost"] == 0 and summary["dropped"] == 0


def test_6_a_second_tcp_client_that_commands_is_told_who_holds_the_port(cli: Cli) -> None:
    emulator = start_emulator(cli, "--tcp", "0", "--seed", "1")
    try:
        url = emulator.info["tcp"]
        holder = cli.start("bench", "set", "--port", url, "--mode", "position", "--setpoint-mm", "100")
        assert holder.stderr is not None
        while "holding board" not in holder.stderr.readline():
            assert holder.poll() is None, holder.communicate()[1]
        second = cli.bench("set", "--port", url, "--mode", "position", "--setpoint-mm", "120", "--for", "1")
        cli.interrupt(holder)
    finally:
        stop_emulator(cli, emulator)
    assert second.returncode == 1
    assert "another host holds the bridge" in second.stderr and "Broken pipe" not in second.stderr
    assert f"held by pneumo-bench set (pid {holder.pid}" in second.stderr, second.stderr


# --- 7: scripting conventions ------------------------------------------------------------------------------
def test_7_campaign_run_json_prints_json_only(cli: Cli, tmp_path: Path) -> None:
    out = cli.bench("campaign", "run", str(tiny_campaign(tmp_path)), "--out", str(tmp_path / "r"), "--json")
    assert out.returncode == 0, out.stderr
    (summary,) = json_lines(out.stdout)
    assert summary["runs_done"] == 1 and summary["failures"] == []
    assert "Table 1" in out.stderr  # the tables go to stderr


@pytest.mark.parametrize("command", ["monitor", "campaign check"])
def test_7_a_closed_pipe_ends_the_command_quietly_as_unix_tools_do(
    cli: Cli, emulator: RunningEmulator, command: str
) -> None:
    args = f"monitor --port {emulator.port} --json" if command == "monitor" else "campaign check paper"
    shell = f"set -o pipefail; {sys.executable} -m bench {args} | head -n 1"
    out = subprocess.run(
        ["bash", "-c", shell],
        capture_output=True,
        text=True,
        env=cli.env,
        cwd=cli.cwd,
        timeout=120,
        check=False,
    )
    # 128 + SIGPIPE, as `yes | head -n 1`; a check prints a few kB, which the pipe may take whole before
    # head closes it (then it ends 0, as `seq 3 | head -n 1` does)
    assert out.returncode in ((141,) if command == "monitor" else (0, 141)), out.stderr
    assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr
    assert len(out.stdout.splitlines()) == 1


def test_7_sigint_always_stops_a_campaign_with_130(cli: Cli, tmp_path: Path) -> None:
    campaign = tiny_campaign(tmp_path, repeats=6)
    moments = [0.3 + 0.45 * k for k in range(10)]  # from start-up through the runs to the report
    seen_done = 0
    for k, moment in enumerate(moments):
        out_dir = tmp_path / f"r{k}"
        process = cli.start("bench", "campaign", "run", str(campaign), "--out", str(out_dir))
        time.sleep(moment)
        if process.poll() is not None:  # it finished before the moment: nothing to interrupt
            assert process.returncode == 0
            continue
        out, err = cli.interrupt(process)
        assert "Traceback" not in err
        if process.returncode == 0:  # the signal came as it was exiting, its work done: nothing stopped
            assert out.strip().splitlines()[-1].startswith("report: "), (moment, out[-2000:])
            assert (out_dir / "report.md").is_file()
            continue
        # 130 from the command; killed by SIGINT itself (the shell's 130 too) in the instant before the
        # interpreter has its handler
        assert process.returncode in (130, -signal.SIGINT), (moment, err[-2000:])
        seen_done += 1
    assert seen_done >= len(moments) // 2


def test_7_bad_files_are_bad_input_exit_2(cli: Cli, tmp_path: Path) -> None:
    bad_db = tmp_path / "bad.db"
    bad_db.write_text("not a database")
    out = cli.bench("export", str(bad_db), "--csv")
    assert out.returncode == 2, out.stderr
    bad_plant = tmp_path / "bad.toml"
    bad_plant.write_text('kind = "nonlinear"\n[mechanics]\nmoving_mass_kg = -1.0\n')
    out = cli.bench("info", "--plant-params", str(bad_plant))
    assert out.returncode == 2 and "mechanics.moving_mass_kg" in out.stderr


def test_7_info_lists_every_board_on_the_bus(cli: Cli, emulator: RunningEmulator) -> None:
    report = json.loads(cli.bench("info", "--port", emulator.port, "--json").stdout)
    assert [b["address"] for b in report["boards"]] == ["0x10", "0x11"] and report["missing_boards"] == []


def test_7_the_readme_documents_every_command_and_the_exit_codes() -> None:
    readme = (ROOT / "README.md").read_text()
    for command in (
        "campaign report",
        "campaign list",
        "campaign check",
        "ports",
        "export",
        "identify",
        "bridge",
    ):
        assert f"pneumo-bench {command}" in readme, command
    table = readme[readme.index("### Exit codes") :]
    for code in ("| 0 |", "| 1 |", "| 2 |", "| 130 |"):
        assert code in table
    assert "`export`, `campaign check`" in readme  # which commands talk to no board


# --- 8: a user's own cylinder --------------------------------------------------------------------------
def test_8_the_limits_follow_from_the_cylinders_parameters() -> None:
    from emulator.assembly import plant_register_defaults
    from emulator.config import check_plant_mapping
    from protocol.registers import by_name

    limit = by_name("FORCE_LIMIT")
    for bore_mm in (12.0, 16.0, 20.0, 25.0):
        params = check_plant_mapping("nonlinear", {"cylinder": {"bore_mm": bore_mm}}, "test")
        derived = plant_register_defaults(params)
        strongest = max(params.max_push_force_n, params.max_pull_force_n)
        if strongest / limit.scale < limit.maximum:
            assert derived["FORCE_LIMIT"] * limit.scale > strongest
        else:  # no value the register holds is above the cylinder's own force
            assert derived["FORCE_LIMIT"] == 0
    short = check_plant_mapping("nonlinear", {"cylinder": {"stroke_mm": 100.0}}, "test")
    assert plant_register_defaults(short)["SOFT_MAX"] * by_name("SOFT_MAX").scale < 100.0
    assert plant_register_defaults(check_plant_mapping("linear", {}, "test")) == {}


@pytest.mark.parametrize("model", ["position", "force"])
def test_8_a_20_mm_bore_identifies_without_a_force_limit_fault(cli: Cli, tmp_path: Path, model: str) -> None:
    own = tmp_path / "bore20.toml"
    own.write_text('kind = "nonlinear"\n[cylinder]\nbore_mm = 20.0\n')
    out = cli.bench("identify", "--model", model, "--plant-params", str(own), "--out", str(tmp_path / "f"))
    assert out.returncode == 0, out.stderr
    assert "FORCE_LIMIT" not in out.stderr
    assert (tmp_path / "f" / "model.json").is_file()
    set_limit = cli.bench("set", "--plant-params", str(own), "--reg", "FORCE_LIMIT=0", "--json")
    assert set_limit.returncode == 0, set_limit.stderr


def test_8_the_plant_template_of_the_docs_runs(cli: Cli, tmp_path: Path) -> None:
    docs = (ROOT / "docs" / "plant.md").read_text()
    commands = re.findall(r"pneumo-emulator --write-plant-template (\S+?\.(?:toml|json))", docs)
    assert commands, "docs/plant.md shows how to write a plant template"
    out = cli.run("emulator", "--write-plant-template", commands[0])
    assert out.returncode == 0, out.stderr
    template = cli.cwd / commands[0]
    text = template.read_text()
    assert 'kind = "nonlinear"' in text and "bore_mm" in text
    template.write_text(re.sub(r"bore_mm = [0-9.]+", "bore_mm = 20.0", text))
    info = cli.bench("info", "--plant-params", str(template), "--json")
    assert info.returncode == 0, info.stderr
    again = cli.run("emulator", "--write-plant-template", commands[0])
    assert again.returncode == 2 and "exists already" in again.stderr


def test_8_the_emulator_warns_when_tcp_is_reachable_from_other_machines(cli: Cli) -> None:
    process = cli.start("emulator", "--tcp", "0", "--host", "0.0.0.0", "--json")
    assert process.stdout is not None
    assert json.loads(process.stdout.readline())["tcp"]
    _, err = cli.interrupt(process)
    assert process.returncode == 0
    assert "no authentication" in err and "0.0.0.0" in err
    quiet = cli.start("emulator", "--tcp", "0", "--json")
    assert quiet.stdout is not None and quiet.stdout.readline()
    _, err = cli.interrupt(quiet)
    assert "no authentication" not in err


# --- 9: a real USB-UART ------------------------------------------------------------------------------------
def test_9_ports_lists_serial_ports_and_the_running_emulator(cli: Cli, emulator: RunningEmulator) -> None:
    from serial.tools import list_ports

    listing = json.loads(cli.bench("ports", "--json").stdout)
    assert [p["device"] for p in listing["serial"]] == sorted(p.device for p in list_ports.comports())
    for port in listing["serial"]:
        assert set(port) >= {"device", "description", "usb_id", "serial_number", "by_id"}
    (running,) = listing["emulators"]
    assert running["link"] == emulator.port and running["pid"] == emulator.process.pid
    human = cli.bench("ports").stdout
    assert emulator.port in human and "emulators running:" in human


def test_9_a_port_not_found_names_the_ports_there_are(cli: Cli, emulator: RunningEmulator) -> None:
    out = cli.bench("info", "--port", "/dev/ttyUSB-pneumo-missing")
    assert out.returncode == 1
    assert "not found" in out.stderr and "ports here:" in out.stderr and emulator.port in out.stderr


def test_9_by_id_names_resolve_to_their_device(tmp_path: Path) -> None:
    from bench.transport.ports import by_id_names

    device = tmp_path / "ttyUSB7"
    device.write_text("")
    folder = tmp_path / "by-id"
    folder.mkdir()
    (folder / "usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0").symlink_to(device)
    assert by_id_names(folder) == {
        str(device): [str(folder / "usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0")]
    }
    assert by_id_names(tmp_path / "absent") == {}
