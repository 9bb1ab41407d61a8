"""The runs viewer's API, the MQTT source's gap accounting, the addresses and the command line's usage
errors (exit code 2)."""

from __future__ import annotations

import json
import math
import stat
from pathlib import Path

import pytest
from dashboard_helpers import TOKEN, client, make_app, sample

from bench.cli import main
from bench.dashboard.hub import DashboardHub
from bench.dashboard.mqtt_source import MqttSource
from bench.dashboard.runs import RunsError, csv_window, list_runs, load_run
from bench.dashboard.security import (
    AddressError,
    Guard,
    HttpAddress,
    default_token_file,
    exposure_warning,
    parse_http_address,
    persisted_token,
)
from bench.dashboard.server import session_token
from bench.mqtt.payloads import TelemetryBatch, encode_telemetry
from bench.mqtt.settings import parse_mqtt_url
from bench.recording import RecordStream, RunRecorder
from bench.records import Gap
from bench.store import RunStore, SampleWriter, export_run_csv, run_metadata


def write_run(
    path: Path,
    key: str,
    ticks: range,
    scale: float = 1.0,
    gap_at: int | None = None,
    board: int = 0x10,
    step_at: int | None = None,
) -> None:
    """A run of ``board`` over ``ticks`` (position = scale * tick; the setpoint steps from 120 to 150 at
    ``step_at``), with 5 samples lost at ``gap_at``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    store = RunStore.create(path)
    run_id = store.start_run("position_step", run_metadata(port="x", boards={}, extra={"run": {"key": key}}),
                             tick_s=0.01, start_tick=ticks.start)  # fmt: skip
    writer = SampleWriter(path, run_id, tick_s=0.01, start_tick=ticks.start)
    recorder = RunRecorder(writer, RecordStream())
    for tick in ticks:
        if gap_at is not None and gap_at <= tick < gap_at + 5:
            continue
        s = sample(tick, board)._replace(position_mm=scale * tick)
        if step_at is not None and tick >= step_at:
            s = s._replace(setpoint=150.0)
        if gap_at is not None and tick == gap_at + 5:
            s = s._replace(gap=Gap(board, gap_at, gap_at + 4, 5, 0))
        recorder.offer(s)
    writer.close()
    store.finish_run(run_id, "completed")
    store.close()


@pytest.fixture
def results(tmp_path: Path) -> Path:
    root = tmp_path / "paper-1"
    root.mkdir()
    (root / "campaign.json").write_text(json.dumps({"name": "paper"}))
    write_run(
        root / "runs" / "simulation" / "position_step.r1.db", "simulation/position_step/r1", range(100, 20100)
    )
    write_run(root / "runs" / "experiment" / "position_step.r1.db", "experiment/position_step/r1",
              range(0, 3000), scale=2.0, gap_at=1000)  # fmt: skip
    return root


def test_a_results_folder_lists_every_run_and_a_run_comes_back_decimated_with_its_gaps(results: Path) -> None:
    listing = list_runs(results)
    assert listing["kind"] == "results"
    labels = sorted(r["label"] for r in listing["runs"])
    assert labels == ["experiment/position_step/r1", "simulation/position_step/r1"]
    sim = next(r for r in listing["runs"] if r["label"].startswith("simulation"))
    assert sim["samples"] == 20000 and sim["boards"] == ["0x10"] and sim["status"] == "completed"
    run = load_run(sim["db"], sim["run_id"], None, points=2000)
    assert run["decimated"] is True and len(run["time_s"]) <= 2000
    assert run["time_s"][0] == 0.0 and math.isclose(run["time_s"][-1], 199.99)
    assert max(run["signals"]["position_mm"]) == pytest.approx(20099.0)  # the peak survives decimation
    exp = next(r for r in listing["runs"] if r["label"].startswith("experiment"))
    run = load_run(exp["db"], exp["run_id"], 0x10)
    assert run["decimated"] is False and run["samples"] == 2995
    assert run["gaps"] == [[pytest.approx(10.0), pytest.approx(10.04), 5]]
    single = list_runs(exp["db"])
    assert single["kind"] == "database" and len(single["runs"]) == 1


def test_the_viewer_refuses_what_is_not_a_run(results: Path, tmp_path: Path) -> None:
    (tmp_path / "notes.db").write_text("not sqlite")
    for path, why in [
        (tmp_path / "nothing-here", "no such file"),
        (tmp_path, "not a campaign results folder"),
        (tmp_path / "notes.db", "not a run database"),
    ]:
        with pytest.raises(RunsError, match=why):
            list_runs(path)
    db = results / "runs" / "simulation" / "position_step.r1.db"
    with pytest.raises(RunsError, match="no samples of board 0x11"):
        load_run(db, 1, 0x11)


def test_the_runs_api_needs_the_token_and_answers_errors_as_4xx(results: Path) -> None:
    app = make_app(DashboardHub(), runs=str(results))
    with client(app) as c:
        assert c.get("/api/runs").status_code == 403
        listing = c.get(f"/api/runs?token={TOKEN}").json()  # the folder given at start
        assert len(listing["runs"]) == 2
        run = listing["runs"][0]
        body = c.get(
            "/api/run", params={"token": TOKEN, "db": run["db"], "run": run["run_id"], "points": 100}
        )
        assert body.status_code == 200 and len(body.json()["time_s"]) <= 100
        bad = c.get("/api/run", params={"token": TOKEN, "db": run["db"], "run": "x"})
        assert bad.status_code == 400 and "run must be an integer" in bad.json()["error"]
        missing = c.get("/api/runs", params={"token": TOKEN, "path": "/no/such/place"})
        assert missing.status_code == 404  # outside the viewer's folder: as if it did not exist


def test_mqtt_batches_lost_in_flight_are_an_unrecorded_gap_and_link_losses_a_link_gap() -> None:
    hub = DashboardHub()
    source = MqttSource(parse_mqtt_url("mqtt://127.0.0.1:1"), hub)

    def batch(seq: int, ticks: range, lost: int = 0) -> bytes:
        return encode_telemetry(TelemetryBatch("lab-a", 0x10, seq, lost, tuple(sample(t) for t in ticks)))

    source.handle("pneumo/v1/lab-a/0x10/telemetry", batch(0, range(0, 10)), 1.0)
    source.handle("pneumo/v1/lab-a/0x10/telemetry", batch(1, range(10, 20)), 1.0)
    source.handle("pneumo/v1/lab-a/0x10/telemetry", batch(4, range(50, 60)), 1.0)  # batches 2, 3 lost
    source.handle("pneumo/v1/lab-a/0x10/telemetry", batch(5, range(63, 70), lost=3), 1.0)  # 60-62: the link
    source.handle("pneumo/v1/lab-a/0x10/state", b'{"lease": "held", "commands_enabled": true}', 1.0)
    source.handle("pneumo/v1/lab-a/0x10/telemetry", b"{not json", 1.0)
    with hub.locked() as boards:
        buffer = boards["lab-a/0x10"]
        assert [(g.first_tick, g.last_tick, g.lost_samples, g.kind) for g in buffer.gaps] == [
            (20, 49, 30, "unrecorded"),
            (60, 62, 3, "link"),
        ]
        assert buffer.health.samples == 37 and buffer.extra == {"lease": "held", "commands_enabled": True}
    assert source.bad_messages == 1


def test_addresses_and_the_warning_off_loopback() -> None:
    assert parse_http_address("127.0.0.1:8050") == HttpAddress("127.0.0.1", 8050)
    assert parse_http_address(":0") == HttpAddress("127.0.0.1", 0)
    assert parse_http_address("[::1]:9000").loopback
    for bad in ("8050", "127.0.0.1:http", "127.0.0.1:70000", "::1:80", "a b:80"):
        with pytest.raises(AddressError):
            parse_http_address(bad)
    assert exposure_warning(HttpAddress("localhost", 1)) is None
    warning = exposure_warning(HttpAddress("0.0.0.0", 8050))
    assert warning is not None and "reachable from other machines" in warning
    wildcard = Guard(TOKEN, HttpAddress("0.0.0.0", 8050))
    assert wildcard.origin_ok("http://lab-pc.local:8050", "lab-pc.local:8050", 8050)
    assert not wildcard.origin_ok("http://evil.example:8050", "lab-pc.local:8050", 8050)
    assert Guard(TOKEN, HttpAddress("127.0.0.1", 8050)).origin_ok(None, None, 8050)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["dashboard", "--http", "localhost"], "not HOST:PORT"),
        (["dashboard", "--enable-commands", "0x10,zz"], "not a board address"),
        (["dashboard", "--mqtt", "http://broker"], "mqtt"),
        (["dashboard", "--mqtt", "mqtt://127.0.0.1", "--port", "/dev/null"], "does not take --port"),
        (["dashboard", "--mqtt", "mqtt://127.0.0.1", "--enable-commands", "0x10"], "own topics"),
        (["dashboard", "--buffer-s", "0"], "--buffer-s"),
        (["dashboard", "--runs", "/no/such/results"], "no such file"),
        (["campaign", "run", "paper", "--dashboard", "127.0.0.1:99999"], "0..65535"),
    ],
)
def test_bad_input_is_a_clear_error_and_exit_code_2(argv: list[str], message: str, capsys, tmp_path) -> None:
    if argv[0] == "campaign":
        argv = [*argv, "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_bad_token_in_the_environment_is_refused(monkeypatch, capsys) -> None:
    monkeypatch.setenv("PNEUMO_DASHBOARD_TOKEN", "short")
    assert main(["dashboard"]) == 2
    assert "PNEUMO_DASHBOARD_TOKEN" in capsys.readouterr().err


def test_the_token_is_kept_in_a_file_only_its_user_reads_and_reused(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.delenv("PNEUMO_DASHBOARD_TOKEN", raising=False)
    path = tmp_path / "config" / "pneumo-hil" / "dashboard.token"
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    assert default_token_file() == path
    token = session_token()
    assert path.read_text().strip() == token and len(token) >= 16
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert session_token() == token  # a restarted server: the same token, so an open tab's cookie works
    monkeypatch.setenv("PNEUMO_DASHBOARD_TOKEN", "x" * 20)
    assert session_token() == "x" * 20  # the environment wins over the file
    monkeypatch.delenv("PNEUMO_DASHBOARD_TOKEN")
    path.chmod(0o644)  # readable by others: refused, named, with what to do, before anything is served
    assert main(["dashboard", "--boards", "1"]) == 2
    err = capsys.readouterr().err
    assert "may be read by others (mode 0644)" in err and f"chmod 600 {path}" in err
    path.chmod(0o600)
    path.write_text("short\n")
    with pytest.raises(AddressError, match="holds no valid token"):
        persisted_token(path)
    assert path.read_text() == "short\n"  # refused, left as it was


def test_a_run_gives_every_recorded_field_its_setpoint_by_unit_its_step_and_a_window(tmp_path: Path) -> None:
    db = tmp_path / "r.db"
    write_run(db, "experiment/step/r1", range(0, 1000), step_at=400)
    run = load_run(db, 1, 0x10, points=20_000)
    names = [f["name"] for f in run["fields"]]
    assert names == ["position_mm", "force_n", "pwm", "setpoint_mm", "setpoint_n", "setpoint_pwm", "mode",
                     "status", "faults", "seq"]  # fmt: skip
    assert {f["name"]: f["unit"] for f in run["fields"]}["setpoint_n"] == "N"
    assert run["step_s"] == pytest.approx(4.0)  # the first setpoint change, as no plan says where
    # sample(): position mode: its setpoint is a target in mm, nothing on the newton or PWM series
    assert set(run["signals"]["setpoint_mm"]) == {120.0, 150.0}
    assert set(run["signals"]["setpoint_n"]) == {None} and set(run["signals"]["setpoint_pwm"]) == {None}
    window = load_run(db, 1, 0x10, window_s=(3.0, 5.0))
    assert window["time_s"][0] == pytest.approx(3.0) and window["time_s"][-1] == pytest.approx(5.0)
    assert window["shown"] == 201 and window["decimated"] is False and window["samples"] == 1000


def test_the_csv_of_a_window_is_what_export_writes_for_it(tmp_path: Path) -> None:
    db = tmp_path / "r.db"
    write_run(db, "experiment/step/r1", range(0, 1000), gap_at=500)
    text = csv_window(db, 1, 0x10, 4.0, 6.0)
    with RunStore.open(db) as store:
        (exported,) = [p for p in export_run_csv(store, 1, tmp_path) if p.name.endswith("run1.csv")]
    rows = exported.read_text().splitlines()
    t = rows[0].split(",").index("time_s")
    wanted = [rows[0]] + [r for r in rows[1:] if 4.0 <= float(r.split(",")[t]) <= 6.0]
    assert text.splitlines() == wanted and len(wanted) == 1 + 201 - 5  # the 5 lost samples are not rows


def test_a_paused_tile_reads_the_live_samples_at_full_resolution(results: Path) -> None:
    hub = DashboardHub()
    for tick in range(300):
        hub.add_sample("0x10", sample(tick)._replace(force_n=tick / 7), 1000.0)
    with client(make_app(hub)) as c:
        body = c.get("/api/live", params={"token": TOKEN, "board": "0x10", "from_tick": 100, "to_tick": 109})
        assert body.status_code == 200
        rows = body.json()["rows"]
        assert [r[0] for r in rows] == list(range(100, 110)) and rows[3][3] == 103 / 7  # not rounded
        assert (
            c.get(
                "/api/live", params={"token": TOKEN, "board": "0x99", "from_tick": 1, "to_tick": 2}
            ).status_code
            == 404
        )
        bad = c.get("/api/live", params={"token": TOKEN, "board": "0x10", "from_tick": 5, "to_tick": 1})
        assert bad.status_code == 400 and "to_tick" in bad.json()["error"]
        assert c.get("/api/live", params={"board": "0x10", "from_tick": 1, "to_tick": 2}).status_code == 403
