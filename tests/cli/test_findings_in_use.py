"""One test per finding of trying the bench as a new user would (README and docs only, and probes of bad
input), each run the way the finding was met, with the installed commands (``python -m bench`` on this
checkout), asserting what the user wants now:

- registers by name and observers: ``get``; ``monitor``, ``get`` and ``info`` watch while another program
  holds the board; a refused command names the owner and how to reach the boards; through a bridge, on MQTT;
- the traps a controls researcher hits: compliance entered where the rod is, Ctrl-C leaves the board idle and
  fault-free, a fault named with its cure, ``--from-csv`` on the bench's own export, a setpoint outside the
  soft limits, ``set --json``'s summary, an MQTT NO_SUCH_BOARD with its id, a pty-to-TCP switch within 2 s;
- bad input on the dashboard: deep or binary websocket messages, bad run ids, paths outside the viewer's
  folder, a corrupt run database among good ones; a lone 0x00 claims nothing.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from docs_runner import Subscriber, mosquitto
from helpers.cli import Cli, RunningEmulator, json_lines, start_emulator, stop_emulator
from test_findings import tiny_campaign

pytestmark = pytest.mark.timeout(600)


def board_state(cli: Cli, port: str) -> dict[str, object]:
    (board,) = json.loads(cli.bench("info", "--port", port, "--board", "0x10", "--json").stdout)["boards"]
    return board


def wait_for_line(process: subprocess.Popen[str], text: str, timeout_s: float = 60.0) -> str:
    """Read the process's stderr until a line holds ``text``; what was read."""
    assert process.stderr is not None
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line:
            break
        seen.append(line)
        if text in line:
            return "".join(seen)
    pytest.fail(f"no {text!r} on stderr:\n{''.join(seen)[-3000:]}")


@pytest.fixture
def tcp_emulator(cli: Cli, tmp_path: Path) -> Iterator[RunningEmulator]:
    """Two boards in real time on a pty link and a TCP port."""
    running = start_emulator(cli, "--boards", "2", "--pty", "--link", str(tmp_path / "pneumo0"), "--tcp", "0")
    yield running
    stop_emulator(cli, running)


# --- registers by name and observers ------------------------------------------------------------------------
def test_get_reads_registers_by_name_in_their_units(cli: Cli, emulator: RunningEmulator) -> None:
    assert cli.bench("set", "--port", emulator.port, "--reg", "KS=0.75").returncode == 0
    out = cli.bench("get", "--port", emulator.port, "ks", "POSITION_SETPOINT", "--raw")
    assert out.returncode == 0, out.stderr
    assert "KS                 0.750 N/mm  (raw 750)" in out.stdout
    assert "POSITION_SETPOINT  100.00 mm  (raw 10000)" in out.stdout
    got = json.loads(
        cli.bench("get", "--port", emulator.port, "--board", "0x01", "TIME_MODE", "--json").stdout
    )
    assert (
        got["board"] == "0x01"
        and got["registers"] == {"TIME_MODE": 0}
        and got["units"]["TIME_MODE"] == "enum"
    )
    every = json.loads(cli.bench("get", "--port", emulator.port, "--all", "--json").stdout)["registers"]
    assert every["KS"] == 0.75 and "CLEAR_FAULTS" not in every  # write-only registers cannot be read
    typo = cli.bench("get", "--port", emulator.port, "FORCE_LIMT")
    assert typo.returncode == 2 and "did you mean FORCE_LIMIT" in typo.stderr
    assert cli.bench("get", "--port", emulator.port, "CLEAR_FAULTS").returncode == 2


def test_monitor_get_and_info_watch_while_set_holds_the_board(cli: Cli, emulator: RunningEmulator) -> None:
    holder = cli.start(  # held until Ctrl-C: however slow a loaded machine starts the observers
        "bench", "set", "--port", emulator.port, "--mode", "position", "--setpoint-mm", "120"
    )
    wait_for_line(holder, "holding board 0x10")
    watchers = [
        cli.start("bench", "monitor", "--port", emulator.port, "--duration", "3", "--json") for _ in "ab"
    ]
    read = cli.bench("get", "--port", emulator.port, "MODE", "POSITION_SETPOINT", "--json")
    info = cli.bench("info", "--port", emulator.port, "--json")
    outs = [watcher.communicate(timeout=60) for watcher in watchers]
    assert holder.poll() is None, holder.communicate()[1]
    _, holder_err = cli.interrupt(holder)
    assert holder.returncode == 0, holder_err  # watched by two monitors, a get and an info: undisturbed
    assert "went idle on its own" not in holder_err
    for watcher, (out, err) in zip(watchers, outs, strict=True):
        assert watcher.returncode == 0, err
        samples = [line for line in json_lines(out) if "tick" in line]
        modes = [s["mode"] for s in samples]
        assert len(samples) > 100 and set(modes) == {2}, modes  # position, at 100 Hz
    assert json.loads(read.stdout)["registers"] == {"MODE": 2, "POSITION_SETPOINT": 120.0}
    assert json.loads(info.stdout)["boards"][0]["mode"] == "position"
    # one read: two reads of a live board differ (max_tick_lateness_us moves with the host's load)
    left = board_state(cli, emulator.port)
    assert (left["mode"], left["faults"]) == ("idle", [])


def test_a_refused_command_names_the_owner_and_how_to_reach_the_boards(
    cli: Cli, emulator: RunningEmulator
) -> None:
    holder = cli.start("bench", "set", "--port", emulator.port, "--mode", "position", "--setpoint-mm", "110")
    wait_for_line(holder, "holding board 0x10")
    second = cli.bench("set", "--port", emulator.port, "--mode", "idle")
    cli.interrupt(holder)
    assert second.returncode == 1
    assert f"held by pneumo-bench set (pid {holder.pid}" in second.stderr, second.stderr
    assert f"pneumo-bench monitor --port {emulator.port}" in second.stderr  # how to watch meanwhile
    assert f"observers at {emulator.info['observe']}" in second.stderr


def test_monitor_and_get_watch_through_the_bridge_and_a_refusal_says_how(
    cli: Cli, emulator: RunningEmulator, tmp_path: Path
) -> None:
    with mosquitto(tmp_path / "broker") as broker:
        url = f"mqtt://127.0.0.1:{broker['port']}"
        subscriber = Subscriber("127.0.0.1", int(str(broker["port"])), ["pneumo/v1/#"])
        bridge = cli.start(
            "bench", "bridge", "--port", emulator.port, "--mqtt", url, "--bench-id", "lab-a",
            "--enable-commands", "0x10",
        )  # fmt: skip
        try:
            wait_for_line(bridge, "commands enabled for")
            watched = cli.bench("monitor", "--mqtt", url, "--bench-id", "lab-a", "--duration", "2", "--json")
            read = cli.bench("get", "--mqtt", url, "--bench-id", "lab-a", "POSITION", "KS", "--json")
            refused = cli.bench("set", "--port", emulator.port, "--mode", "position", "--for", "1")
            _publish(url, "pneumo/v1/lab-a/0x33/cmd/setpoint", {"position_mm": 100, "id": "x1"})
            deadline = time.monotonic() + 10
            while not subscriber.seen('"id":"x1"') and time.monotonic() < deadline:
                time.sleep(0.1)
        finally:
            cli.interrupt(bridge)
            subscriber.close()
    samples = [line for line in json_lines(watched.stdout) if "tick" in line]
    assert watched.returncode == 0 and len(samples) > 100, watched.stderr
    assert json_lines(watched.stdout)[-1]["summary"]["source"] == "pneumo/v1/lab-a/0x10/telemetry"
    got = json.loads(read.stdout)
    assert read.returncode == 0 and got["registers"]["KS"] == 1.0 and got["units"]["POSITION"] == "mm"
    assert refused.returncode == 1 and "held by pneumo-bench bridge" in refused.stderr, refused.stderr
    assert f"monitor --mqtt mqtt://127.0.0.1:{broker['port']} --bench-id lab-a" in refused.stderr
    (reply,) = [json.loads(p) for t, p in subscriber.messages if t == "pneumo/v1/lab-a/0x33/reply/setpoint"]
    assert reply["id"] == "x1" and reply["error"]["code"] == "NO_SUCH_BOARD"  # the id is echoed


def test_the_mqtt_compliance_setpoint_is_r_f_in_newtons_as_docs_mqtt_md_says(
    cli: Cli, emulator: RunningEmulator, tmp_path: Path
) -> None:
    """docs/mqtt.md: in compliance a sample's ``setpoint`` is eq (41)'s r_F = ks e + I in N, not the target
    in mm. With kI 0, I holds still, so between samples of one target r_F moves by -ks times the rod's
    move."""
    ks = 0.5
    written = cli.bench("set", "--port", emulator.port, "--reg", "KI=0", "--reg", f"KS={ks}")
    assert written.returncode == 0, written.stderr
    topic = "pneumo/v1/lab-a/0x10"

    def compliance_samples(subscriber: Subscriber) -> list[dict[str, Any]]:
        batches = [json.loads(p) for t, p in list(subscriber.messages) if t == f"{topic}/telemetry"]
        return [s for batch in batches for s in batch["samples"] if s["mode"] == 4]

    def wait(condition: Callable[[], bool], what: str, subscriber: Subscriber) -> None:
        deadline = time.monotonic() + 60
        while not condition():
            if time.monotonic() > deadline:
                replies = [p for t, p in subscriber.messages if "/reply/" in t]
                pytest.fail(f"no {what} within 60 s; replies: {replies}")
            time.sleep(0.1)

    with mosquitto(tmp_path / "broker") as broker:
        url = f"mqtt://127.0.0.1:{broker['port']}"
        subscriber = Subscriber("127.0.0.1", int(str(broker["port"])), [f"{topic}/#"])
        bridge = cli.start(
            "bench", "bridge", "--port", emulator.port, "--mqtt", url, "--bench-id", "lab-a",
            "--enable-commands", "0x10",
        )  # fmt: skip
        try:
            wait_for_line(bridge, "commands enabled for")
            # once: the banner comes after the broker holds the bridge's command subscriptions
            _publish(url, f"{topic}/cmd/mode", {"mode": "compliance", "lease_ms": 30000})
            wait(lambda: subscriber.seen(f"{topic}/reply/mode"), "reply to the mode command", subscriber)
            wait(lambda: len(compliance_samples(subscriber)) > 50, "compliance samples", subscriber)
            _publish(url, f"{topic}/cmd/setpoint", {"position_mm": 60.0, "lease_ms": 30000})
            moving = lambda: sum(s["position_mm"] < 80 for s in compliance_samples(subscriber)) > 100  # noqa: E731
            wait(moving, "move of the rod towards the 60 mm target", subscriber)
            _publish(url, f"{topic}/cmd/stop", {})
        finally:
            cli.interrupt(bridge)
            subscriber.close()
    samples = compliance_samples(subscriber)
    position = np.array([s["position_mm"] for s in samples])
    setpoint = np.array([s["setpoint"] for s in samples])
    moved = position < 99.0  # after the target's move to 60 mm: the spring pulls the rod
    slope = np.polyfit(position[moved], setpoint[moved], 1)[0]
    assert slope == pytest.approx(-ks, rel=0.05)  # N per mm: r_F, not the 60 mm target
    assert not np.any(np.isclose(setpoint[moved], 60.0))


def _publish(url: str, topic: str, payload: dict[str, object]) -> None:
    import aiomqtt

    host, port = urllib.parse.urlsplit(url).hostname, urllib.parse.urlsplit(url).port

    async def send() -> None:
        async with aiomqtt.Client(str(host), int(port or 1883)) as client:
            await client.publish(topic, json.dumps(payload), qos=1)

    asyncio.run(send())


def test_a_lone_delimiter_claims_nothing(cli: Cli, tcp_emulator: RunningEmulator) -> None:
    host, port = tcp_emulator.info["tcp"].removeprefix("socket://").rsplit(":", 1)
    with socket.create_connection((host, int(port))) as sock:
        sock.sendall(b"\x00")  # the docs' advice before a session; it is no frame
        time.sleep(0.2)
        out = cli.bench(
            "set", "--port", tcp_emulator.port, "--mode", "position", "--setpoint-mm", "105", "--for", "0.5"
        )
    assert out.returncode == 0, out.stderr  # within 2 s of the 0x00: the pty host commands at once
    assert "waiting" not in out.stderr


def test_a_switch_from_pty_to_tcp_within_2_s_waits_for_the_hold_and_says_so(
    cli: Cli, tcp_emulator: RunningEmulator
) -> None:
    seen = []
    for _ in range(5):  # the second command must reach the port within 2 s of the first's last frame
        first = cli.bench(
            "set", "--port", tcp_emulator.port, "--mode", "position", "--setpoint-mm", "105", "--for", "0.5"
        )
        started = time.monotonic()
        second = cli.bench(
            "set", "--port", tcp_emulator.info["tcp"], "--mode", "position", "--setpoint-mm", "110",
            "--for", "0.5",
        )  # fmt: skip
        assert first.returncode == 0 and second.returncode == 0, second.stderr
        seen.append(second.stderr)
        if "waiting" in second.stderr:  # it came within the hold (a loaded machine may start it later)
            break
    else:
        pytest.fail(f"no attempt of 5 came within the hold:\n{seen[-1]}")
    assert "let the bridge go" in seen[-1] and "frees it 2 s after the last frame" in seen[-1]
    assert time.monotonic() - started < 10


# --- traps a controls researcher hits --------------------------------------------------------------------
def test_set_compliance_from_idle_enters_where_the_rod_is_then_moves_the_target(
    cli: Cli, emulator: RunningEmulator
) -> None:
    moved = cli.bench(
        "set", "--port", emulator.port, "--mode", "position", "--setpoint-mm", "50", "--for", "3"
    )
    assert moved.returncode == 0, moved.stderr
    out = cli.bench(
        "set", "--port", emulator.port, "--mode", "compliance", "--target-mm", "100", "--ks", "0.5",
        "--ki", "0", "--for", "5", "--json",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    first, *states, summary = json_lines(out.stdout)
    anchor = first["compliance_entry"]["anchor_mm"]
    assert 40 < anchor < 60 and first["compliance_entry"]["target_mm"] == 100  # entered at the rod
    assert f"entered compliance at the rod's position {anchor:.2f} mm" in out.stderr
    live = [s["state"] for s in states]
    assert all(s["mode"] == "compliance" and s["position_setpoint_mm"] == 100 for s in live)
    assert live[-1]["position_mm"] > 80  # the spring pulls the rod to the target (it stayed at 49 mm before)
    assert all(s["force_reference_n"] is not None for s in live[1:])  # r_F is shown, not FORCE_SETPOINT
    assert max(abs(s["force_reference_n"]) for s in live) > 5
    assert summary["summary"]["compliance_entry"] == first["compliance_entry"]
    assert summary["summary"]["left_idle"] is True and summary["summary"]["states"] == len(live)


def test_a_setpoint_below_soft_min_is_refused_with_the_range(cli: Cli, emulator: RunningEmulator) -> None:
    out = cli.bench("set", "--port", emulator.port, "--mode", "position", "--setpoint-mm", "1", "--for", "1")
    assert out.returncode == 2
    assert "below SOFT_MIN" in out.stderr and "[2.00, 198.00] mm" in out.stderr
    assert board_state(cli, emulator.port)["position_setpoint_mm"] == 100.0  # nothing written


@pytest.mark.parametrize("after_s", [0.5, 4.0, 8.0])  # from the pilot's start: through its bursts and holds
def test_ctrl_c_during_identify_on_a_port_leaves_the_board_idle_and_fault_free(
    cli: Cli, emulator: RunningEmulator, tmp_path: Path, after_s: float
) -> None:
    process = cli.start(
        "bench", "identify", "--port", emulator.port, "--model", "position", "--out", str(tmp_path / "id")
    )
    wait_for_line(process, "identify: pilot run")
    time.sleep(after_s)
    assert process.poll() is None, process.communicate()[1]
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=30)
    assert process.returncode == 130
    time.sleep(1.0)  # a board left active would trip its watchdog by now (500 ms)
    board = board_state(cli, emulator.port)
    assert board["mode"] == "idle" and board["faults"] == [], board


def test_a_fault_error_names_the_fault_and_how_to_clear_it(cli: Cli, emulator: RunningEmulator) -> None:
    trip = (
        "import asyncio, sys\nfrom bench.client import BoardClient\n"
        "async def main():\n"
        "    client = await BoardClient.connect(sys.argv[1])\n"
        "    await client.write(0x10, {'WATCHDOG_MS': 100, 'PWM_OPEN_LOOP': 0, 'MODE': 1})\n"
        "    await client.close()\n"
        "asyncio.run(main())\n"
    )
    subprocess.run([sys.executable, "-c", trip, emulator.port], env=cli.env, check=True, timeout=60)
    time.sleep(0.5)  # nobody feeds it: the watchdog latches
    refused = cli.bench("set", "--port", emulator.port, "--mode", "position", "--for", "1")
    assert refused.returncode == 1
    assert "FAULT_ACTIVE" in refused.stderr and "WATCHDOG (No valid host frame" in refused.stderr
    assert "--clear-faults" in refused.stderr
    cleared = cli.bench(
        "set", "--port", emulator.port, "--clear-faults", "--mode", "position", "--for", "0.5"
    )
    assert cleared.returncode == 0, cleared.stderr


def test_identify_from_csv_keeps_the_excitation_rows_of_the_benchs_own_export(
    cli: Cli, tmp_path: Path
) -> None:
    ident = cli.bench("identify", "--model", "position", "--out", str(tmp_path / "id"), "--json")
    assert ident.returncode == 0, ident.stderr
    model = json.loads((tmp_path / "id" / "model.json").read_text())
    db, run = model["sources"][0].split("#run")[0], model["sources"][0].split("#run")[1].split("/")[0]
    assert cli.bench("export", db, "--csv", "--out", str(tmp_path / "csv")).returncode == 0
    csv = str(tmp_path / "csv" / f"ident-run{run}.csv")
    common = ("identify", "--from-csv", csv, "--input", "pwm", "--output", "position_mm", "--ts", "0.01")
    default = cli.bench(*common, "--out", str(tmp_path / "default"), "--json")
    every = cli.bench(*common, "--out", str(tmp_path / "every"), "--all-rows")
    chosen = cli.bench(
        *common, "--out", str(tmp_path / "where"), "--where", "mode=5", "--split-at-gaps", "--json"
    )
    bad = cli.bench(*common, "--out", str(tmp_path / "bad"), "--where", "mode5")
    assert default.returncode == 0, default.stderr
    fit = json.loads(default.stdout)["fit_pct"]
    assert fit > 50 and json.loads(default.stdout)["csv_rows"] == [
        "mode=5"
    ]  # a model (every row: -6469 %); docs/design.md quotes the figure, checked by scripts/doc_figures.py
    assert json.loads(chosen.stdout)["fit_pct"] == fit
    assert every.returncode == 2 and "worse than the output's mean" in every.stderr
    assert bad.returncode == 2 and "COLUMN=VALUE" in bad.stderr
    saved = json.loads((tmp_path / "default" / "model.json").read_text())
    assert saved["csv_rows"] == ["mode=5"]


# --- bad input on the dashboard and the runs viewer -------------------------------------------------------
@pytest.fixture
def dashboard(cli: Cli) -> Iterator[tuple[subprocess.Popen[str], str]]:
    process = cli.start(
        "bench", "dashboard", "--boards", "1", "--http", "127.0.0.1:0", "--runs", str(cli.cwd)
    )
    assert process.stdout is not None
    url = None
    deadline = time.monotonic() + 60
    while url is None and time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        url = line.strip() if "?token=" in line else None
    assert url is not None, process.communicate(timeout=30)[1]
    yield process, url
    cli.interrupt(process)


def test_the_dashboard_survives_deep_json_and_binary_frames(
    dashboard: tuple[subprocess.Popen[str], str],
) -> None:
    import websockets.sync.client as ws_client

    process, url = dashboard
    parts = urllib.parse.urlsplit(url)
    token = urllib.parse.parse_qs(parts.query)["token"][0]
    endpoint = f"ws://{parts.netloc}/ws?token={token}"
    origin = f"http://{parts.netloc}"
    hello = json.dumps({"type": "hello", "tab": "t1", "epoch": None})

    def answer(ws: object) -> dict[str, object]:
        """The next message that is not a periodic frame or fill."""
        while True:
            message = json.loads(ws.recv(timeout=10))  # type: ignore[attr-defined]
            if message["type"] not in ("frame", "fill"):
                return message  # type: ignore[no-any-return]

    with ws_client.connect(endpoint, origin=origin) as ws:  # type: ignore[arg-type]
        ws.send(hello)
        assert answer(ws)["type"] == "welcome"
        ws.send("[" * 30000 + "]" * 30000)  # 60 kB nested JSON
        error = answer(ws)
        assert error["type"] == "error" and "nested too deep" in str(error["message"])
        ws.send(json.dumps({"type": "view", "window_s": 10, "width_px": 300}))  # still served
        assert answer(ws)["type"] == "welcome"
    with ws_client.connect(endpoint, origin=origin) as ws:  # type: ignore[arg-type]
        ws.send(hello)
        ws.recv(timeout=10)
        ws.send(b"\x00\x01binary")
        with pytest.raises(Exception, match="1003"):
            while True:
                ws.recv(timeout=10)
    with ws_client.connect(endpoint, origin=origin) as ws:  # type: ignore[arg-type]
        ws.send(hello)
        assert answer(ws)["type"] == "welcome"  # the server lives on
    assert process.poll() is None


def _get(url: str) -> tuple[int, dict[str, object]]:
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def test_the_runs_viewer_answers_bad_requests_4xx_and_serves_only_its_folder(
    cli: Cli, tmp_path: Path
) -> None:
    results = cli.cwd / "results-tiny"
    ran = cli.bench("campaign", "run", str(tiny_campaign(tmp_path, repeats=2)), "--out", str(results))
    assert ran.returncode == 0, ran.stderr
    runs_dir = results / "runs" / "simulation"
    (runs_dir / "empty.db").write_bytes(b"")
    (runs_dir / "corrupt.db").write_bytes(b"SQLite format 3\x00" + os.urandom(2000))
    foreign = sqlite3.connect(runs_dir / "foreign.db")
    foreign.execute("create table notes (text)")
    foreign.commit()
    foreign.close()
    (runs_dir / "position_step.r1.interrupted-1.db").write_bytes(b"not a database")
    process = cli.start(
        "bench", "dashboard", "--boards", "1", "--http", "127.0.0.1:0", "--runs", str(results)
    )
    assert process.stdout is not None
    url = ""
    while "?token=" not in url:
        url = process.stdout.readline()
        assert url, process.communicate(timeout=30)[1]
    base, token = url.strip().split("/?token=")
    try:
        status, listing = _get(f"{base}/api/runs?token={token}")
        assert status == 200
        assert len(listing["runs"]) == 2  # the good runs are listed
        bad = sorted(Path(str(u["db"])).name for u in listing["unreadable"])  # type: ignore[union-attr]
        assert bad == ["corrupt.db", "empty.db", "foreign.db", "position_step.r1.interrupted-1.db"]
        run = listing["runs"][0]  # type: ignore[index]
        db = urllib.parse.quote(str(run["db"]))  # type: ignore[index]
        assert _get(f"{base}/api/run?token={token}&db={db}&run={run['run_id']}")[0] == 200  # type: ignore[index]
        status, body = _get(f"{base}/api/run?token={token}&db={db}&run=99999999999999999999")
        assert status == 400 and "run must be 1.." in str(body["error"])
        outside = [
            _get(f"{base}/api/runs?token={token}&path={urllib.parse.quote(p)}") for p in ("/root", "/no/such")
        ]
        assert [s for s, _ in outside] == [404, 404]
        assert outside[0][1]["error"] == outside[1][1]["error"].replace("/no/such", "/root")  # type: ignore[union-attr]
        assert "not a campaign results folder" not in str(outside[0][1])
        escape = _get(
            f"{base}/api/run?token={token}&db={urllib.parse.quote(str(tmp_path / 'tiny.toml'))}&run=1"
        )
        assert escape[0] == 404
    finally:
        cli.interrupt(process)
