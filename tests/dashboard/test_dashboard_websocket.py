"""The websocket protocol through Starlette's test client: frames, resume with no gap (from the buffer and
from the run database), gaps drawn and counted where samples were never recorded, the Origin and the
token."""

from __future__ import annotations

import json
import time

import pytest
from dashboard_helpers import (
    ORIGIN,
    TOKEN,
    buckets_of,
    client,
    feed,
    frames_until,
    hello,
    make_app,
    sample,
    ws_url,
)
from starlette.websockets import WebSocketDisconnect

from bench.dashboard.embedded import StoreBackfill
from bench.dashboard.hub import DashboardHub
from bench.dashboard.protocol import ProtocolError, parse_message
from bench.recording import RecordStream, RunRecorder
from bench.records import Gap
from bench.store import RunStore, SampleWriter, run_metadata

HEADERS = {"origin": ORIGIN}


def complete(buckets: dict[int, list[float]], first_k: int, end_k: int, per_bucket: int = 10) -> list[int]:
    """The bucket indexes of ``first_k..end_k - 1`` that are missing or short of samples."""
    return [k for k in range(first_k, end_k) if k not in buckets or buckets[k][1] != per_bucket]


def has_board(message: dict, key: str = "0x10") -> bool:
    return message["type"] == "frame" and key in message["boards"]


def test_a_frame_carries_buckets_of_the_window_raw_samples_and_the_state() -> None:
    hub = DashboardHub()
    feed(hub, range(1000))
    with client(make_app(hub)) as c, c.websocket_connect(ws_url(), headers=HEADERS) as ws:
        ws.send_text(hello(window_s=30, width_px=300))
        welcome = ws.receive_json()
        assert (
            welcome["type"] == "welcome" and welcome["bucket_ticks"] == 10 and welcome["epoch"] == hub.epoch
        )
        frame = frames_until(ws, has_board)[-1]
        board = frame["boards"]["0x10"]
        assert board["reset"] is True and board["timeline"] == [[0, 0]]
        assert [b[0] for b in board["buckets"]] == list(range(0, 99))  # 99 is the current bucket: raw only
        assert all(b[1] == 10 for b in board["buckets"])
        assert [r[0] for r in board["raw"]] == list(range(990, 1000))
        assert board["raw"][0][1] == 1000.0 * 1000  # the host's receive time, in ms
        state = board["state"]
        assert state["tick"] == 999 and state["mode"] == "position" and state["samples"] == 1000
        feed(hub, range(1000, 1025))
        later = frames_until(ws, lambda m: has_board(m) and "raw" in m["boards"]["0x10"])[-1]["boards"][
            "0x10"
        ]
        assert "reset" not in later
        assert [b[0] for b in later.get("buckets", [])] == [99, 100, 101]
        assert [r[0] for r in later["raw"]] == list(range(1000, 1025))


def test_resume_after_a_reconnect_fills_the_gap_from_the_buffer() -> None:
    hub = DashboardHub()
    feed(hub, range(1000))
    seen = []
    with client(make_app(hub)) as c:
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(hello())
            epoch = ws.receive_json()["epoch"]
            seen += frames_until(ws, has_board)
        feed(hub, range(1000, 1500))  # while the page is away
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            cursors = {"0x10": {"tick": 999, "segment": 0}}
            ws.send_text(hello(epoch=epoch, cursors=cursors))
            ws.receive_json()
            resumed = frames_until(ws, has_board)
            seen += resumed
    board = resumed[-1]["boards"]["0x10"]
    assert "reset" not in board and "gaps" not in board
    assert board["buckets"][0][0] == 99  # the cursor's bucket again, complete this time
    assert complete(buckets_of(seen), 0, 149) == []


def test_resume_fills_from_the_run_database_what_scrolled_out_of_the_buffer(tmp_path) -> None:
    path = tmp_path / "session.db"
    store = RunStore.create(path)
    run_id = store.start_run("dashboard", run_metadata(port="x", boards={}), tick_s=0.01)
    writer = SampleWriter(path, run_id, tick_s=0.01)
    hub = DashboardHub(buffer_s=2.0)  # 200 samples in memory
    stream = RecordStream()
    stream.subscribe(hub.on_record)
    recorder = RunRecorder(writer, stream)
    hub.backfill = StoreBackfill(path)
    hub.link_up(session=run_id)
    for tick in range(1000):
        recorder.offer(sample(tick))
    writer.flush()  # what scrolled out of a buffer of seconds was committed long ago (every 0.2 s)
    seen = []
    with client(make_app(hub)) as c:
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(hello())
            epoch = ws.receive_json()["epoch"]
            first = frames_until(ws, lambda m: m["type"] == "fill")  # a fresh page's window, from the store
            seen += first
        assert first[-1]["buckets"][0][0] == 0
        for tick in range(1000, 2000):
            recorder.offer(sample(tick))
        writer.flush()
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(hello(epoch=epoch, cursors={"0x10": {"tick": 999}}))
            ws.receive_json()
            resumed = frames_until(ws, lambda m: m["type"] == "fill")
            seen += resumed
    writer.close()
    store.close()
    fill = resumed[-1]
    assert fill["buckets"][0][0] == 99 and fill["bucket_ticks"] == 10
    frame = next(m for m in resumed if has_board(m))["boards"]["0x10"]
    assert "gaps" not in frame
    assert complete(buckets_of(seen), 0, 199) == []


def test_after_a_server_restart_the_samples_it_never_recorded_are_a_counted_gap() -> None:
    hub = DashboardHub()  # a new server: a new epoch, its first sample at tick 1200
    feed(hub, range(1200, 1500))
    with client(make_app(hub)) as c, c.websocket_connect(ws_url(), headers=HEADERS) as ws:
        ws.send_text(hello(epoch="an-earlier-server", cursors={"0x10": {"tick": 999}}))
        assert ws.receive_json()["epoch"] != "an-earlier-server"
        board = frames_until(ws, has_board)[-1]["boards"]["0x10"]
    assert "reset" not in board  # the page keeps what it drew before the restart
    assert board["gaps"] == [[1000, 1199, 200, "unrecorded"]]
    assert board["buckets"][0][0] == 120


def test_without_a_store_a_range_older_than_the_buffer_is_a_counted_unavailable_gap() -> None:
    hub = DashboardHub(buffer_s=2.0)
    feed(hub, range(1000))
    with client(make_app(hub)) as c:
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(hello())
            epoch = ws.receive_json()["epoch"]
            frames_until(ws, has_board)
        feed(hub, range(1000, 2000))
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(hello(epoch=epoch, cursors={"0x10": {"tick": 999}}))
            ws.receive_json()
            board = frames_until(ws, has_board)[-1]["boards"]["0x10"]
    assert board["gaps"] == [[1000, 1799, 800, "unavailable"]]


def test_link_gaps_travel_once_and_a_restarted_device_continues_the_tile() -> None:
    hub = DashboardHub()
    feed(hub, range(100))
    with client(make_app(hub)) as c, c.websocket_connect(ws_url(), headers=HEADERS) as ws:
        ws.send_text(hello())
        ws.receive_json()
        frames_until(ws, has_board)
        hub.add_sample("0x10", sample(110, gap=Gap(0x10, 100, 109, 10, 0)), 1000.0)
        with_gap = frames_until(ws, lambda m: has_board(m) and "gaps" in m["boards"]["0x10"])[-1]
        assert with_gap["boards"]["0x10"]["gaps"] == [[100, 109, 10, "link"]]
        assert with_gap["boards"]["0x10"]["state"]["link_lost"] == 10
        feed(hub, range(5, 20), rx_s=1002.0)  # the device started again, 2 s later
        restarted = frames_until(
            ws, lambda m: has_board(m) and len(m["boards"]["0x10"].get("timeline", [])) > 1
        )
        board = restarted[-1]["boards"]["0x10"]
        assert "reset" not in board  # the page keeps what it drew
        assert board["timeline"] == [[0, 0], [310, 305]]  # tick 5 placed 200 ticks after tick 110
        assert board["raw"][-1][0] == 19 + 305 and board["state"]["device_tick"] == 19
        assert board["gaps"] == [[111, 309, 199, "outage"]] and board["state"]["restarts"] == 1


def test_a_frame_goes_out_every_50_ms_whatever_the_input_rate() -> None:
    hub = DashboardHub()
    feed(hub, range(10))
    with client(make_app(hub)) as c, c.websocket_connect(ws_url(), headers=HEADERS) as ws:
        ws.send_text(hello())
        ws.receive_json()
        t0 = time.monotonic()
        frames = [ws.receive_json() for _ in range(21)]
        elapsed = time.monotonic() - t0
    assert [f["seq"] for f in frames] == list(range(1, 22))
    # 21 frames at 50 ms take 1.05 s: none early; the upper bound only says they keep coming without
    # input, generous for a loaded machine
    assert 0.8 <= elapsed <= 6.0


def test_a_page_that_sends_no_hello_or_a_bad_message_is_told_why() -> None:
    with client(make_app(DashboardHub())) as c:
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(json.dumps({"type": "renew"}))
            assert "hello" in ws.receive_json()["message"]
            with pytest.raises(WebSocketDisconnect):
                ws.receive_json()
        with c.websocket_connect(ws_url(), headers=HEADERS) as ws:
            ws.send_text(hello())
            ws.receive_json()
            ws.send_text('{"type": "view", "window_s": 0, "width_px": 300}')
            error = frames_until(ws, lambda m: m["type"] == "error")[-1]
            assert "window_s" in error["message"]
    for bad, why in [
        ("[1]", "object"),
        ('{"type": "nope"}', "unknown message type"),
        ('{"type": "hello", "tab": "a b"}', "tab"),
        ('{"type": "hello", "tab": "t", "cursors": {"0x10": {"tick": -1, "segment": 0}}}', "cursor"),
        ('{"type": "command", "board": 16, "command": "stop"}', "strings"),
    ]:
        with pytest.raises(ProtocolError, match=why):
            parse_message(bad)


@pytest.mark.parametrize(
    ("url", "headers"),
    [
        ("/ws", {"origin": ORIGIN}),  # no token
        ("/ws?token=wrong-token-0123456789", {"origin": ORIGIN}),
        (f"/ws?token={TOKEN}", {"origin": "http://127.0.0.1:9999"}),  # another page of this machine
        (f"/ws?token={TOKEN}", {"origin": "http://evil.example:8050"}),
        (f"/ws?token={TOKEN}", {"origin": "null"}),
    ],
)
def test_a_websocket_without_the_token_or_from_a_foreign_origin_is_refused(url: str, headers: dict) -> None:
    with (
        client(make_app(DashboardHub())) as c,
        pytest.raises(WebSocketDisconnect) as refused,
        c.websocket_connect(url, headers=headers),
    ):
        pass
    assert refused.value.code == 1008


def test_the_page_needs_the_token_once_then_its_cookie() -> None:
    with client(make_app(DashboardHub())) as c:
        assert c.get("/").status_code == 403
        assert c.get("/static/dashboard.js").status_code == 403
        first = c.get(f"/?token={TOKEN}", follow_redirects=False)
        assert first.status_code == 303 and first.headers["location"] == "/"
        cookie = first.headers["set-cookie"]
        assert "HttpOnly" in cookie and "SameSite=strict" in cookie
        page = c.get("/")  # the client kept the cookie
        assert page.status_code == 200 and "uPlot.iife.min.js" in page.text
        assert c.get("/static/vendor/uPlot.iife.min.js").text.startswith(
            "/*! https://github.com/leeoniya/uPlot"
        )
        assert c.get("/static/../app.py").status_code == 404
        assert c.get("/", headers={"origin": "http://127.0.0.1:9999"}).status_code == 403
        with c.websocket_connect("/ws", headers={**HEADERS, "cookie": cookie.split(";")[0]}) as ws:
            ws.send_text(hello())
            assert ws.receive_json()["type"] == "welcome"


def test_a_window_across_a_device_restart_is_filled_from_both_runs_of_the_session(tmp_path) -> None:
    path = tmp_path / "session.db"
    store = RunStore.create(path)
    hub = DashboardHub(buffer_s=2.0)  # 200 samples in memory: the rest comes from the store
    hub.backfill = StoreBackfill(path)
    expected: dict[int, int] = {}  # timeline bucket -> samples recorded in it
    for first, rx0 in ((3000, 100.0), (0, 120.0)):  # the second run: the emulator restarted 10 s later
        run_id = store.start_run("dashboard", run_metadata(port="x", boards={}), tick_s=0.01)
        writer = SampleWriter(path, run_id, tick_s=0.01)
        hub.link_up(session=run_id)
        for i, tick in enumerate(range(first, first + 1000)):
            writer.add(sample(tick))  # the store first, then the view, as a recorder does
            hub.add_sample("0x10", sample(tick), rx0 + i * 0.01)
        writer.close()
        with hub.locked() as boards:
            offset = boards["0x10"].timeline_offset
        for tick in range(first, first + 1000):
            expected[(tick + offset) // 10] = expected.get((tick + offset) // 10, 0) + 1
        hub.link_down("DeviceDisconnected")
    with client(make_app(hub)) as c, c.websocket_connect(ws_url(), headers=HEADERS) as ws:
        ws.send_text(json.dumps({"type": "hello", "tab": "t", "view": {"window_s": 60, "width_px": 600}}))
        assert ws.receive_json()["bucket_ticks"] == 10
        seen = frames_until(ws, lambda m: m["type"] == "fill")
        seen += frames_until(ws, has_board)
    store.close()
    got = buckets_of(seen)
    timeline = next(m for m in seen if has_board(m))["boards"]["0x10"]["timeline"]
    assert timeline[0] == [3000, 0] and timeline[1][1] > 3000  # the second run placed after the first
    last_k = max(expected)
    for k, n in expected.items():
        if k < last_k:  # the newest bucket is still open: its samples travel raw
            assert got.get(k, [k, 0])[1] == n, (k, got.get(k), n)


def test_a_restarted_server_continues_the_timeline_of_a_page_that_saw_a_device_restart() -> None:
    hub = DashboardHub()  # a new server, its device at tick 700 (the page had it at 500, as tick 9500)
    feed(hub, range(700, 800), rx_s=1010.0)
    with client(make_app(hub)) as c, c.websocket_connect(ws_url(), headers=HEADERS) as ws:
        cursor = {"tick": 9500, "device_tick": 500, "rx_ms": 1008000.0}
        ws.send_text(hello(epoch="an-earlier-server", cursors={"0x10": cursor}))
        ws.receive_json()
        board = frames_until(ws, has_board)[-1]["boards"]["0x10"]
    assert "reset" not in board  # the page keeps what it drew
    assert board["timeline"] == [[9700, 9000]]  # the device's tick 700 where the page has it
    assert board["gaps"] == [[9501, 9699, 199, "unrecorded"]]
    assert board["raw"][-1][0] == 9799 and board["state"]["device_tick"] == 799
