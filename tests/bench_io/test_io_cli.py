"""The pneumo-bench commands as a user runs them (subprocesses): info, set, monitor, export, exit codes."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers.processes import emulator_process

from bench.records import TelemetrySample
from bench.store import RunStore, SampleWriter
from protocol.constants import PROTOCOL_MAJOR, PROTOCOL_MINOR

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def bench(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
        check=False,
    )


@pytest.fixture(scope="module")
def port() -> Iterator[str]:
    with emulator_process() as info:
        yield info["pty"]


def test_info_without_port_starts_the_builtin_emulator() -> None:
    out = bench("info", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["builtin_emulator"] is True and report["fixture"] is True
    assert report["bridge"]["kind"] == "bridge"
    assert report["bridge"]["protocol"] == f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}"
    (board,) = report["boards"]
    assert board["address"] == "0x10" and board["mode"] == "idle" and board["simulated"] is True


def test_the_builtin_emulator_takes_the_users_plant_file(tmp_path: Path) -> None:
    own = tmp_path / "my_cylinder.toml"
    own.write_text('kind = "nonlinear"\n[initial]\nposition_mm = 42.0\n')
    out = bench("info", "--plant-params", str(own), "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["boards"][0]["position_mm"] == pytest.approx(42.0)

    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "nonlinear"\n[mechanics]\nmoving_mass_kg = -1.0\n')
    refused = bench("info", "--plant-params", str(bad))
    assert refused.returncode == 2  # bad input, as the emulator itself says
    assert "refused to start" in refused.stderr and "mechanics.moving_mass_kg" in refused.stderr

    missing = bench("info", "--plant-params", str(tmp_path / "absent.toml"))
    assert missing.returncode == 2 and "no such plant parameter file" in missing.stderr


def test_set_then_info_on_a_port(port: str) -> None:
    args = ("--port", port, "--mode", "compliance", "--target-mm", "110", "--ks", "0.5", "--for", "0.5")
    out = bench("set", *args, "--json")
    assert out.returncode == 0, out.stderr
    written = json.loads(out.stdout.splitlines()[0])
    assert written["registers"]["MODE"] == "compliance"
    assert written["registers"]["POSITION_SETPOINT"] == pytest.approx(110.0)
    assert written["registers"]["KS"] == pytest.approx(0.5)
    *_, last_state, summary = (json.loads(line) for line in out.stdout.splitlines())
    assert last_state["state"]["mode"] == "compliance"
    assert summary["summary"]["left_idle"] is True and summary["summary"]["ended"] == "--for 0.5 s"
    info = json.loads(bench("info", "--port", port, "--json").stdout)
    assert info["builtin_emulator"] is False
    assert info["boards"][0]["mode"] == "idle"  # set put it idle when it ended
    assert info["boards"][0]["position_setpoint_mm"] == pytest.approx(110.0)
    assert bench("set", "--port", port, "--mode", "idle").returncode == 0


def test_monitor_streams_json_lines_with_a_summary_last(port: str) -> None:
    # a lockstep device runs while its holder grants ticks: here 'set', which paces it in real time
    holder = subprocess.Popen(
        [sys.executable, "-m", "bench.cli", "set", "--port", port, "--mode", "position", "--for", "4"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=ENV,
        text=True,
    )
    try:
        out = bench("monitor", "--port", port, "--duration", "1.5", "--period", "2", "--json")
    finally:
        _, holder_err = holder.communicate(timeout=60)
    assert holder.returncode == 0, holder_err  # monitor, an observer, never disturbed the holder
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    samples, summary = lines[:-1], lines[-1]["summary"]
    assert len(samples) == summary["samples"] > 10
    ticks = [s["tick"] for s in samples]
    assert all(b - a == 2 for a, b in itertools.pairwise(ticks))
    assert summary["link_lost"] == 0 and summary["dropped"] == 0


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (("set",), 2, "nothing to set"),
        (("set", "--setpoint-mm", "250"), 2, "POSITION_SETPOINT"),
        (("info", "--port", "/dev/ttyUSB-pneumo-missing"), 1, "not found"),
        (("export", "missing.db", "--csv"), 2, "does not exist"),
        (("export", "missing.db"), 2, "--csv"),
        (("frobnicate",), 2, "invalid choice"),
    ],
)
def test_errors_have_specific_messages_and_exit_codes(args: tuple[str, ...], code: int, message: str) -> None:
    out = bench(*args)
    assert out.returncode == code
    assert message in out.stderr


def _sample(board: int, tick: int) -> TelemetrySample:
    return TelemetrySample(board, tick, 50.0, 1.0, 0, 50.0, 2, 0, 0, tick % 256)


def test_export_writes_csv_beside_or_into_out(tmp_path: Path) -> None:
    db = tmp_path / "step.db"
    with RunStore.create(db) as store:
        run_id = store.start_run("step", {}, tick_s=0.01)
        with SampleWriter(db, run_id, tick_s=0.01) as writer:
            for tick in range(5):
                writer.add(_sample(0x10, tick))
        store.finish_run(run_id, "completed")
    out = bench("export", str(db), "--csv", "--out", str(tmp_path / "csv"), "--json")
    assert out.returncode == 0, out.stderr
    files = [Path(p) for p in json.loads(out.stdout)["files"]]
    assert all(p.parent == tmp_path / "csv" and p.exists() for p in files)
    rows = (tmp_path / "csv" / "step-run1.csv").read_text().splitlines()
    assert rows[0].startswith("run_id,board,tick,time_s") and len(rows) == 6
