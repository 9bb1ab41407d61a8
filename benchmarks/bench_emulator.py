"""Emulator timing: real-time tick lateness over a pty, and the speed factor of lockstep device time.

(1) Tick lateness in real time, 1 and 8 boards (nonlinear plant, position PFC-O tracking a square setpoint)
    streaming telemetry every tick (100 Hz) over a pty to a reading client in a separate process; p50, p99,
    max and missed ticks over the measurement window (60 s per scenario by default). Two baselines in the
    same run, 1 board, 10 s each: the naive wait (plain ``asyncio.sleep`` to the deadline) instead of the
    hybrid wait of emulator/devicetime/waiting.py, and the hybrid wait without SCHED_FIFO
    (emulator/devicetime/priority.py), which shows what the machine's other load does to a normal process.
(2) Speed factor (device seconds per wall second) in lockstep ("--speed max"), one board: end to end over
    a pty - the emulator as a subprocess exactly as the bench starts it, this process the client granting
    credit 20 ticks at a time and decoding every tick's telemetry - and in-process without I/O (the same
    frames fed to ``Bridge.receive_bytes``, telemetry taken and discarded), the baseline of the pty figure;
    in-process with 8 boards twice, on the Python firmware and plant and on the C ones (``--firmware c
    --plant-impl c``: the goal allows them; the line says which ran).

Every board is kept active: the reader's keep-alive is a KeepAlive listing the boards (a request to the
bridge feeds no board's watchdog), and each run ends by reading every board's MODE and FAULTS.
Lateness is taken twice per tick: when the tick starts, and when its telemetry leaves for the link.
Goals (as the speed issue states them): lockstep in-process with 8 active boards >= 100x real time; p99
lateness with 8 active boards below 0.5 ms, when the telemetry leaves.
Usage: ``python benchmarks/bench_emulator.py [--quick]``. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from emulator import prepare_firmware, prepare_plant_impl  # noqa: E402
from emulator.app import Emulator, build_bridge_for  # noqa: E402
from emulator.config import EmulatorConfig  # noqa: E402
from emulator.devicetime import asyncio_sleep_until, wait_until  # noqa: E402
from protocol.codec import Decoder, encode  # noqa: E402
from protocol.constants import (  # noqa: E402
    BRIDGE_ADDRESS,
    DEFAULT_ACTUATOR_ADDRESS,
    TICK_PERIOD_S,
    DeviceKind,
    Mode,
)
from protocol.messages import (  # noqa: E402
    KeepAlive,
    ReadReply,
    ReadRequest,
    StreamConfig,
    Telemetry,
    WriteRequest,
)
from protocol.registers import by_name  # noqa: E402

LATENESS_S = 60.0
LATENESS_QUICK_S = 5.0
BASELINE_S = 10.0
BASELINE_QUICK_S = 3.0
SPEED_S = 10.0
SPEED_QUICK_S = 3.0
WARMUP_S = 1.0
MANY_BOARDS = 8
GOAL_LOCKSTEP_X = 100.0
"""The issue's goal: lockstep in-process with 8 active boards at least 100x real time."""
GOAL_P99_MS = 0.5
"""The issue's goal: p99 lateness with 8 active boards below 0.5 ms, taken when the telemetry leaves."""
SPEED_WATCHDOG_MS = 5000
"""The speed runs keep the watchdog armed but at 5 s (500 ticks), so credit can run well ahead of the
host's frames (the default 500 ms would trip whenever the host falls 50 ticks behind)."""
CREDIT_CHUNK_TICKS = 50
"""Grant this many ticks at a time."""
CREDIT_WINDOW_TICKS = 4 * CREDIT_CHUNK_TICKS
"""Keep up to this many ticks granted ahead of the telemetry seen."""
KEEPALIVE_S = 0.1
"""The reading client sends a KeepAlive listing every board this often in real time: it feeds the boards'
host watchdogs (a request to the bridge feeds none), so they stay in position control, not safe idle."""
SETPOINT_PERIOD_TICKS = 200
"""The setpoint alternates between the two values below every 2 s of device time."""
SETPOINTS_COUNTS = (8000, 12000)
STARTUP_TIMEOUT_S = 60.0

R_MODE = by_name("MODE").address
R_SETPOINT = by_name("POSITION_SETPOINT").address
R_CREDIT = by_name("CREDIT_TICKS", DeviceKind.BRIDGE).address
R_WATCHDOG = by_name("WATCHDOG_MS").address
R_FAULTS = by_name("FAULTS").address


def board_addresses(n: int) -> tuple[int, ...]:
    return tuple(DEFAULT_ACTUATOR_ADDRESS + i for i in range(n))


def setup_frames(boards: tuple[int, ...], seq: int = 1, watchdog_ms: int | None = None) -> list[bytes]:
    """Position mode at the first setpoint on every board, telemetry every tick for all of them."""
    writes = [(R_SETPOINT, SETPOINTS_COUNTS[0]), (R_MODE, Mode.POSITION)]
    if watchdog_ms is not None:
        writes.insert(0, (R_WATCHDOG, watchdog_ms))
    frames = [encode(WriteRequest(address=b, seq=seq, writes=writes)) for b in boards]
    frames.append(encode(StreamConfig(address=BRIDGE_ADDRESS, seq=seq, period_ticks=1, boards=list(boards))))
    return frames


def setpoint_frame(board: int, tick: int, seq: int) -> bytes:
    value = SETPOINTS_COUNTS[(tick // SETPOINT_PERIOD_TICKS) % 2]
    return encode(WriteRequest(address=board, seq=seq, writes=[(R_SETPOINT, value)]))


# ------------------------------------------------------------------------------------------------ the reader
def reader_main(url: str, seconds: float, boards: tuple[int, ...]) -> int:
    """The reading client of (1), in its own process: configure, then read and decode for ``seconds``."""
    import serial

    port = serial.Serial(url, timeout=0.02)
    decoder = Decoder()
    port.write(b"\x00" + b"".join(setup_frames(boards)))
    frames = samples = lost = 0
    last_seq: int | None = None
    seq = 1
    ready_sent = False
    end = time.monotonic() + seconds + WARMUP_S
    next_keepalive = time.monotonic()
    next_setpoint_tick = SETPOINT_PERIOD_TICKS
    while time.monotonic() < end:
        data = port.read(max(1, port.in_waiting))
        for event in decoder.feed(data):
            if isinstance(event, Telemetry):
                if last_seq is not None:
                    lost += (event.seq - last_seq - 1) % 256
                last_seq = event.seq
                frames += 1
                samples += len(event.samples)
                if not ready_sent:
                    print("ready", flush=True)
                    ready_sent = True
                if event.tick >= next_setpoint_tick:
                    seq = seq % 255 + 1
                    port.write(b"".join(setpoint_frame(b, event.tick, seq) for b in boards))
                    next_setpoint_tick += SETPOINT_PERIOD_TICKS
        now = time.monotonic()
        if now >= next_keepalive:
            seq = seq % 255 + 1
            port.write(encode(KeepAlive(address=BRIDGE_ADDRESS, seq=seq, boards=boards)))
            next_keepalive = now + KEEPALIVE_S
    active = boards_active(port, decoder, boards, seq)
    port.close()
    report = {"frames": frames, "samples": samples, "lost_frames": lost, "boards_active": active}
    print(json.dumps(report), flush=True)
    return 0


def boards_active(port: Any, decoder: Decoder, boards: tuple[int, ...], seq: int) -> int:
    """Boards still in position control with no latched fault at the end (all of them, if the keep-alive
    fed them): read MODE and FAULTS of each."""
    active = 0
    for board in boards:
        seq = seq % 255 + 1
        port.write(encode(ReadRequest(address=board, seq=seq, registers=[R_MODE, R_FAULTS])))
        deadline = time.monotonic() + 1.0
        reply = None
        while reply is None and time.monotonic() < deadline:
            for event in decoder.feed(port.read(max(1, port.in_waiting))):
                if isinstance(event, ReadReply) and event.address == board and event.seq == seq:
                    reply = event.as_dict()
        if reply is not None and reply.get(R_MODE) == Mode.POSITION and reply.get(R_FAULTS) == 0:
            active += 1
    return active


# ------------------------------------------------------------------------------------------ (1) lateness
async def lateness_scenario(
    n_boards: int, seconds: float, naive: bool, realtime_priority: bool = True, builds: str = "python"
) -> dict[str, Any]:
    """Real-time lateness of ``n_boards`` over a pty to a reader process; ``builds``: the firmware and the
    plant implementation ("python" or "c", both alike)."""
    prepare_firmware(builds)
    prepare_plant_impl(builds)
    config = EmulatorConfig(
        addresses=board_addresses(n_boards),
        plant="nonlinear",
        seed=0,
        realtime_priority=realtime_priority,
        firmware=builds,
        plant_impl=builds,
    )
    emulator = Emulator(config, waiter=asyncio_sleep_until if naive else wait_until)
    info = await emulator.start()
    reader = await asyncio.create_subprocess_exec(
        sys.executable, __file__, "--reader", str(info.pty), str(seconds), str(n_boards),
        stdout=asyncio.subprocess.PIPE, cwd=REPO_ROOT,
    )  # fmt: skip
    assert reader.stdout is not None
    try:
        line = await asyncio.wait_for(reader.stdout.readline(), STARTUP_TIMEOUT_S)
        if line.strip() != b"ready":
            raise RuntimeError(f"reader did not start: {line!r}")
        await asyncio.sleep(WARMUP_S)
        emulator.clock.lateness.reset()
        emulator.clock.delivery_lateness.reset()
        dropped_before = emulator.endpoints[0].outbox.telemetry_dropped
        ticks_before = emulator.bridge.tick_count
        await asyncio.sleep(seconds)
        summary = emulator.clock.lateness.summary()
        delivery = emulator.clock.delivery_lateness.summary()
        ticks = emulator.bridge.tick_count - ticks_before
        dropped = emulator.endpoints[0].outbox.telemetry_dropped - dropped_before
        report = json.loads(await asyncio.wait_for(reader.stdout.readline(), STARTUP_TIMEOUT_S))
        await reader.wait()
    finally:
        if reader.returncode is None:
            reader.kill()
            await reader.wait()
        await emulator.stop()
    return {
        "boards": n_boards,
        "builds": builds,
        "wait": ("asyncio.sleep" if naive else "hybrid") + ("" if realtime_priority else ", SCHED_OTHER"),
        "seconds": seconds,
        "ticks": ticks,
        "p50_ms": summary.p50_ms,
        "p99_ms": summary.p99_ms,
        "max_ms": summary.max_ms,
        "missed_ticks": summary.missed_ticks,
        "telemetry_p50_ms": delivery.p50_ms,
        "telemetry_p99_ms": delivery.p99_ms,
        "telemetry_max_ms": delivery.max_ms,
        "telemetry_dropped": dropped,
        "reader": report,
    }


# ------------------------------------------------------------------------------------- (2) speed factors
def speed_inprocess(
    seconds: float, n_boards: int = 1, firmware: str = "python", plant_impl: str = "python"
) -> dict[str, Any]:
    """Lockstep without I/O: the same host frames fed to the bridge, telemetry taken and dropped; every
    board kept active (a KeepAlive listing them all after each chunk, the setpoints every 2 s).
    ``firmware`` and ``plant_impl``: the emulator's --firmware and --plant-impl (C ones built first)."""
    boards = board_addresses(n_boards)
    prepare_firmware(firmware)
    prepare_plant_impl(plant_impl)
    config = EmulatorConfig(
        addresses=boards, plant="nonlinear", seed=0, speed=None, firmware=firmware, plant_impl=plant_impl
    )
    bridge = build_bridge_for(config)
    for frame in setup_frames(boards, watchdog_ms=SPEED_WATCHDOG_MS):
        bridge.receive_bytes(frame)
    bridge.take_outgoing()
    seq = 1
    ticks = 0
    start = time.perf_counter()
    end = start + seconds
    while True:
        for _ in range(CREDIT_CHUNK_TICKS):
            bridge.tick()
            bridge.take_outgoing()
        ticks += CREDIT_CHUNK_TICKS
        seq = seq % 255 + 1
        if ticks % SETPOINT_PERIOD_TICKS == 0:
            bridge.receive_bytes(b"".join(setpoint_frame(b, ticks, seq) for b in boards))
        else:
            bridge.receive_bytes(encode(KeepAlive(address=BRIDGE_ADDRESS, seq=seq, boards=boards)))
        if time.perf_counter() >= end:
            break
    elapsed = time.perf_counter() - start
    return {
        "boards": n_boards,
        "firmware": firmware,
        "plant_impl": plant_impl,
        "ticks": ticks,
        "seconds": elapsed,
        "speed_factor": ticks * TICK_PERIOD_S / elapsed,
        "boards_active": _active_inprocess(bridge, boards, seq),
    }


def _active_inprocess(bridge: Any, boards: tuple[int, ...], seq: int) -> int:
    """Boards of an in-process bridge still in position control with no latched fault."""
    active = 0
    decoder = Decoder()
    for board in boards:
        seq = seq % 255 + 1
        bridge.receive_bytes(encode(ReadRequest(address=board, seq=seq, registers=[R_MODE, R_FAULTS])))
        for event in decoder.feed(b"".join(bridge.take_outgoing())):
            if isinstance(event, ReadReply) and event.address == board:
                values = event.as_dict()
                active += values.get(R_MODE) == Mode.POSITION and values.get(R_FAULTS) == 0
    return active


def speed_over_pty(seconds: float) -> dict[str, Any]:
    """Lockstep end to end: ``python -m emulator --pty --speed max --json``; this process grants credit."""
    import serial

    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    )
    started = time.perf_counter()
    process = subprocess.Popen(
        [sys.executable, "-m", "emulator", "--pty", "--speed", "max", "--json", "--log-level", "WARNING"],
        cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert process.stdout is not None
        info = json.loads(process.stdout.readline())
        startup_s = time.perf_counter() - started
        boards = tuple(info["boards"])
        port = serial.Serial(info["pty"], timeout=0.01)
        decoder = Decoder()
        port.write(b"\x00" + b"".join(setup_frames(boards, watchdog_ms=SPEED_WATCHDOG_MS)))
        seq = 1
        granted = 0
        latest = 0
        frames = lost = 0
        last_seq: int | None = None
        next_setpoint = SETPOINT_PERIOD_TICKS
        start = time.perf_counter()
        end = start + seconds
        first_tick: int | None = None
        while time.perf_counter() < end:
            if granted - latest < CREDIT_WINDOW_TICKS - CREDIT_CHUNK_TICKS:
                seq = seq % 255 + 1
                port.write(
                    encode(
                        WriteRequest(address=BRIDGE_ADDRESS, seq=seq, writes=[(R_CREDIT, CREDIT_CHUNK_TICKS)])
                    )
                )
                granted += CREDIT_CHUNK_TICKS
            data = port.read(max(1, port.in_waiting))
            for event in decoder.feed(data):
                if isinstance(event, Telemetry):
                    latest = event.tick + 1
                    if first_tick is None:
                        first_tick = event.tick
                    if last_seq is not None:
                        lost += (event.seq - last_seq - 1) % 256
                    last_seq = event.seq
                    frames += 1
                    if latest >= next_setpoint:
                        seq = seq % 255 + 1
                        port.write(setpoint_frame(boards[0], latest, seq))
                        next_setpoint += SETPOINT_PERIOD_TICKS
        elapsed = time.perf_counter() - start
        port.close()
    finally:
        process.terminate()
        process.wait(timeout=10)
    ticks = latest - (first_tick or 0)
    return {
        "ticks": ticks,
        "seconds": elapsed,
        "speed_factor": ticks * TICK_PERIOD_S / elapsed,
        "telemetry_frames": frames,
        "telemetry_lost": lost,
        "startup_s": startup_s,
    }


# ---------------------------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 s lateness scenarios, 3 s speed runs")
    parser.add_argument("--reader", nargs=3, metavar=("URL", "SECONDS", "BOARDS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.reader:
        url, seconds, n_boards = args.reader
        return reader_main(url, float(seconds), board_addresses(int(n_boards)))

    logging.basicConfig(level=logging.WARNING, format="  (emulator log: %(message)s)")
    lateness_s = LATENESS_QUICK_S if args.quick else LATENESS_S
    baseline_s = BASELINE_QUICK_S if args.quick else BASELINE_S
    speed_s = SPEED_QUICK_S if args.quick else SPEED_S
    naive_baseline, normal_baseline, measured = lateness_part(lateness_s, baseline_s)
    inprocess, many, pty = speed_part(speed_s)
    eight, eight_c = measured[1], measured[2]
    print(
        f"goals: lockstep in-process with {MANY_BOARDS} active boards >= {GOAL_LOCKSTEP_X:g}x real time: "
        f"{many[0]['speed_factor']:.1f}x (Python plant, Python firmware), {many[1]['speed_factor']:.1f}x "
        f"(C plant, C firmware); p99 lateness with {MANY_BOARDS} active boards, when the telemetry leaves, "
        f"< {GOAL_P99_MS:g} ms: {eight['telemetry_p99_ms']:.3f} ms (Python), "
        f"{eight_c['telemetry_p99_ms']:.3f} ms (C)"
    )
    summary = summarise(naive_baseline, normal_baseline, measured, inprocess, many, pty)
    summary.update({"lateness_seconds": lateness_s, "quick": args.quick})
    print(json.dumps(summary))
    return 0


def lateness_part(
    lateness_s: float, baseline_s: float
) -> tuple[dict[str, Any], dict[str, Any], list[dict[str, Any]]]:
    """Part (1): the two baselines (asyncio.sleep, SCHED_OTHER) and the measured scenarios (one board, many),
    printed as they run; (naive baseline, SCHED_OTHER baseline, measured)."""
    print(
        f"(1) real-time tick lateness over a pty, telemetry every tick to a reader process, {lateness_s:g} s"
    )
    plan = [  # (boards, naive wait, SCHED_FIFO, seconds, builds): two baselines, then the measured scenarios
        (1, True, True, baseline_s, "python"),
        (1, False, False, baseline_s, "python"),
        (1, False, True, lateness_s, "python"),
        (MANY_BOARDS, False, True, lateness_s, "python"),
        (MANY_BOARDS, False, True, lateness_s, "c"),
    ]
    scenarios = []
    for n_boards, naive, realtime_priority, seconds, builds in plan:
        result = asyncio.run(lateness_scenario(n_boards, seconds, naive, realtime_priority, builds))
        scenarios.append(result)
        print(
            f"  {result['boards']} board(s), {result['builds']:>6} builds, {result['wait']:>24} wait: "
            f"p50 {result['p50_ms']:.3f} ms, "
            f"p99 {result['p99_ms']:.3f} ms, max {result['max_ms']:.3f} ms, missed {result['missed_ticks']} "
            f"of {result['ticks']} ticks; when the telemetry leaves: p99 "
            f"{result['telemetry_p99_ms']:.3f} ms, "
            f"max {result['telemetry_max_ms']:.3f} ms; reader got {result['reader']['frames']} frames (with "
            f"warm-up), lost {result['reader']['lost_frames']}, dropped {result['telemetry_dropped']}; "
            f"{result['reader']['boards_active']} of {result['boards']} boards active at the end"
        )
    naive_baseline, normal_baseline, measured = scenarios[0], scenarios[1], scenarios[2:]
    reference = measured[0]["p99_ms"]
    print(
        f"  p99 ratio, 1 board: asyncio.sleep / hybrid {naive_baseline['p99_ms'] / reference:.1f}x, "
        f"SCHED_OTHER / SCHED_FIFO {normal_baseline['p99_ms'] / reference:.1f}x"
    )
    return naive_baseline, normal_baseline, measured


def speed_part(
    speed_s: float,
) -> tuple[dict[str, Any], tuple[dict[str, Any], dict[str, Any]], dict[str, Any]]:
    """Part (2): the lockstep speed factor in-process (one board; many, with the Python and with the C
    firmware and plant) and end to end over a pty, printed; (in-process, (many Python, many C), pty)."""
    print(f"(2) lockstep speed factor, nonlinear plant, position PFC-O, {speed_s:g} s each")
    inprocess = speed_inprocess(speed_s)
    many = speed_inprocess(speed_s, MANY_BOARDS)
    many_c = speed_inprocess(speed_s, MANY_BOARDS, firmware="c", plant_impl="c")
    for run in (inprocess, many, many_c):
        print(
            f"  in-process, no I/O, {run['boards']} board(s), {run['firmware']} firmware, "
            f"{run['plant_impl']} plant: {run['speed_factor']:.1f}x real time ({run['ticks']} ticks; "
            f"{run['boards_active']} of {run['boards']} boards active at the end)"
        )
    pty = speed_over_pty(speed_s)
    print(
        f"  end to end over a pty (subprocess): {pty['speed_factor']:.1f}x real time ({pty['ticks']} ticks, "
        f"{pty['telemetry_frames']} telemetry frames, {pty['telemetry_lost']} lost; emulator ready in "
        f"{pty['startup_s']:.2f} s)"
    )
    print(f"  pty / in-process: {pty['speed_factor'] / inprocess['speed_factor']:.2f}")
    return inprocess, (many, many_c), pty


def summarise(
    naive_baseline: dict[str, Any],
    normal_baseline: dict[str, Any],
    measured: list[dict[str, Any]],
    inprocess: dict[str, Any],
    many: tuple[dict[str, Any], dict[str, Any]],
    pty: dict[str, Any],
) -> dict[str, Any]:
    """The last line's JSON object (without the run's settings): the goals' figures first."""
    eight, eight_c = measured[1], measured[2]
    p99 = max(s["p99_ms"] for s in measured)
    python, c = many
    return {
        "lockstep_inprocess_8_boards_x": python["speed_factor"],
        "lockstep_inprocess_8_boards_active": python["boards_active"],
        "lockstep_inprocess_8_boards_c_x": c["speed_factor"],
        "lockstep_inprocess_8_boards_c_active": c["boards_active"],
        "lockstep_inprocess_8_boards_c_over_python": c["speed_factor"] / python["speed_factor"],
        "p99_telemetry_lateness_8_boards_ms": eight["telemetry_p99_ms"],
        "boards_active_8": eight["reader"]["boards_active"],
        "p99_telemetry_lateness_8_boards_c_ms": eight_c["telemetry_p99_ms"],
        "boards_active_8_c": eight_c["reader"]["boards_active"],
        "goal_lockstep_8_boards_x": GOAL_LOCKSTEP_X,
        "goal_p99_lateness_ms": GOAL_P99_MS,
        "p99_telemetry_lateness_ms": max(s["telemetry_p99_ms"] for s in measured),
        "p50_lateness_ms": max(s["p50_ms"] for s in measured),
        "p99_lateness_ms": p99,
        "max_lateness_ms": max(s["max_ms"] for s in measured),
        "missed_ticks": sum(s["missed_ticks"] for s in measured),
        "boards": [s["boards"] for s in measured],
        "lateness_by_boards": {
            str(s["boards"]) + ("" if s["builds"] == "python" else f"_{s['builds']}"): {
                k: s[k] for k in ("p50_ms", "p99_ms", "max_ms", "missed_ticks")
            }
            for s in measured
        },
        "baseline_p99_lateness_ms": naive_baseline["p99_ms"],
        "baseline_max_lateness_ms": naive_baseline["max_ms"],
        "sched_other_p99_lateness_ms": normal_baseline["p99_ms"],
        "sched_other_max_lateness_ms": normal_baseline["max_ms"],
        "sched_other_missed_ticks": normal_baseline["missed_ticks"],
        "telemetry_dropped": sum(s["telemetry_dropped"] for s in measured),
        "speed_factor_pty": pty["speed_factor"],
        "speed_factor_inprocess": inprocess["speed_factor"],
        "pty_over_inprocess": pty["speed_factor"] / inprocess["speed_factor"],
        "startup_s": pty["startup_s"],
    }


if __name__ == "__main__":
    sys.exit(main())
