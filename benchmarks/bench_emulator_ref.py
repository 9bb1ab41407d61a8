"""The Python emulator's lockstep workload written with only the API every tree since the speed issue has,
for comparing an earlier commit on the same workload (an earlier tree's bench_emulator.py let its boards
go idle, which ticks cheaper):

    python3 benchmarks/interleave.py --ref 6172625 --script bench_emulator_ref.py --this-script \\
        --key speed_factor --higher-is-better -- 1 4

The workload is bench_emulator.py's in-process lockstep run: BOARDS boards in position control to the end
(a watchdog of 5 s, a KeepAlive listing them after every 50 ticks, the setpoint alternating every 2 s),
telemetry every tick, no I/O, for SECONDS of wall time. It imports whichever tree is first on
``PYTHONPATH``, and refuses (exit 1) a run whose boards are not all still in position control with no fault
at its end.

Usage: ``python3 benchmarks/bench_emulator_ref.py BOARDS SECONDS``; the last line is one JSON object
(``speed_factor``, x real time, and ``active``).
"""

from __future__ import annotations

import json
import sys
import time

from emulator.app import build_bridge_for
from emulator.config import EmulatorConfig
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, DEFAULT_ACTUATOR_ADDRESS, TICK_PERIOD_S, Mode
from protocol.messages import KeepAlive, ReadReply, ReadRequest, StreamConfig, WriteRequest
from protocol.registers import by_name

CHUNK_TICKS = 50
SETPOINT_PERIOD_TICKS = 200
SETPOINTS_COUNTS = (8000, 12000)
MODE, SETPOINT, WATCHDOG, FAULTS = (
    by_name(name).address for name in ("MODE", "POSITION_SETPOINT", "WATCHDOG_MS", "FAULTS")
)


def main(argv: list[str]) -> int:
    n_boards, seconds = int(argv[0]), float(argv[1])
    boards = tuple(DEFAULT_ACTUATOR_ADDRESS + i for i in range(n_boards))
    bridge = build_bridge_for(EmulatorConfig(addresses=boards, plant="nonlinear", seed=0, speed=None))
    for board in boards:
        writes = [(WATCHDOG, 5000), (SETPOINT, SETPOINTS_COUNTS[0]), (MODE, Mode.POSITION)]
        bridge.receive_bytes(encode(WriteRequest(address=board, seq=1, writes=writes)))
    stream = StreamConfig(address=BRIDGE_ADDRESS, seq=1, period_ticks=1, boards=list(boards))
    bridge.receive_bytes(encode(stream))
    bridge.take_outgoing()
    ticks, seq = 0, 1
    start = time.perf_counter()
    while time.perf_counter() < start + seconds:
        for _ in range(CHUNK_TICKS):
            bridge.tick()
            bridge.take_outgoing()
        ticks += CHUNK_TICKS
        seq = seq % 255 + 1
        if ticks % SETPOINT_PERIOD_TICKS == 0:
            value = SETPOINTS_COUNTS[(ticks // SETPOINT_PERIOD_TICKS) % 2]
            frames = [encode(WriteRequest(address=b, seq=seq, writes=[(SETPOINT, value)])) for b in boards]
            bridge.receive_bytes(b"".join(frames))
        else:
            bridge.receive_bytes(encode(KeepAlive(address=BRIDGE_ADDRESS, seq=seq, boards=boards)))
    speed = ticks * TICK_PERIOD_S / (time.perf_counter() - start)
    active = 0
    for board in boards:
        seq = seq % 255 + 1
        bridge.receive_bytes(encode(ReadRequest(address=board, seq=seq, registers=[MODE, FAULTS])))
        for event in Decoder().feed(b"".join(bridge.take_outgoing())):
            if isinstance(event, ReadReply):
                values = event.as_dict()
                active += values.get(MODE) == Mode.POSITION and values.get(FAULTS) == 0
    print(json.dumps({"speed_factor": speed, "active": active}))
    if active != n_boards:
        print(f"{n_boards - active} of {n_boards} boards left position control", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
