"""In-process speed of the emulated bus: device ticks per wall second of bridge + firmware + plant, no I/O.

The workload is a realistic closed loop: every board in position PFC-O (offset-free, dead-zone compensated)
tracking a square wave of setpoints written by SyncWrite, telemetry of every board streamed every tick and
taken from the bridge. The speed factor is simulated seconds per wall second (ticks x Ts / elapsed).
Run ``python -m emulator.speed [--ticks N] [--boards B] [--plant nonlinear|linear]``; the endpoints'
benchmark (benchmarks/bench_emulator.py) can call :func:`measure_inprocess_speed` for its in-process figure.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass

from emulator.assembly import build_bridge
from emulator.plant.factory import KINDS as PLANT_KINDS
from protocol.codec import encode
from protocol.constants import BRIDGE_ADDRESS, GENERAL_CALL_ADDRESS, TICK_PERIOD_S, Mode
from protocol.messages import StreamConfig, SyncWrite, WriteRequest
from protocol.registers import by_name
from protocol.values import to_raw

SETPOINTS_MM = (80.0, 120.0)
"""The square wave of position setpoints the workload tracks."""
HALF_PERIOD_TICKS = 200
"""Ticks between setpoint changes (2 s)."""
WORKLOAD_DEADZONE_PWM = 35
"""Dead-zone compensation of the workload's boards (below the default valve's 41-count dead zone)."""


@dataclass(frozen=True, slots=True)
class SpeedResult:
    """One measurement."""

    ticks: int
    boards: int
    plant: str
    elapsed_s: float
    ticks_per_s: float
    speed_factor: float


def measure_inprocess_speed(ticks: int = 3000, boards: int = 1, plant: str = "nonlinear") -> SpeedResult:
    """Run the workload for ``ticks`` device ticks and time it with ``time.perf_counter``."""
    bridge = build_bridge(
        boards, None, plant, seed=1, board_registers={"PWM_DEADZONE": WORKLOAD_DEADZONE_PWM, "WATCHDOG_MS": 0}
    )
    setpoint = by_name("POSITION_SETPOINT").address
    mode = by_name("MODE").address
    raw = [to_raw("POSITION_SETPOINT", mm) for mm in SETPOINTS_MM]
    for seq, address in enumerate(bridge.board_addresses()):
        start_position = WriteRequest(address, seq, [(setpoint, raw[0]), (mode, int(Mode.POSITION))])
        bridge.receive_bytes(encode(start_position))
    bridge.receive_bytes(encode(StreamConfig(BRIDGE_ADDRESS, 0, 1, [])))
    bridge.take_outgoing()
    start = time.perf_counter()
    for k in range(ticks):
        if k % HALF_PERIOD_TICKS == 0:
            value = raw[(k // HALF_PERIOD_TICKS) % 2]
            entries = [(address, setpoint, value) for address in bridge.board_addresses()[:8]]
            bridge.receive_bytes(encode(SyncWrite(GENERAL_CALL_ADDRESS, k % 256, 0, entries)))
        bridge.tick()
        bridge.take_outgoing()
    elapsed = time.perf_counter() - start
    rate = ticks / elapsed
    return SpeedResult(ticks, boards, plant, elapsed, rate, rate * TICK_PERIOD_S)


def main(argv: list[str] | None = None) -> int:
    """Print one JSON line with the measurement."""
    parser = argparse.ArgumentParser(prog="python -m emulator.speed", description=__doc__)
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--boards", type=int, default=1)
    parser.add_argument("--plant", choices=PLANT_KINDS, default=PLANT_KINDS[0])
    args = parser.parse_args(argv)
    print(json.dumps(asdict(measure_inprocess_speed(args.ticks, args.boards, args.plant))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
