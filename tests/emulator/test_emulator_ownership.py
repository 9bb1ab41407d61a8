"""One host in charge, one owner per board: a second host is refused with a clear message, a board whose
owner process is killed goes safe within its watchdog time, and the other boards are untouched."""

from __future__ import annotations

import asyncio
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.client import BoardClient
from bench.errors import PortBusy
from emulator.app import EmulatorThread
from emulator.config import EmulatorConfig
from protocol.constants import HOST_HOLD_TIMEOUT_MS, TICK_PERIOD_S, FaultBit, Mode

ROOT = Path(__file__).resolve().parents[2]
OWNED, OTHER = 0x10, 0x11
WATCHDOG_MS = 200
WATCHDOG_TICKS = math.ceil(WATCHDOG_MS / 1000 / TICK_PERIOD_S)


@pytest.fixture
def emulator() -> EmulatorThread:
    config = EmulatorConfig(addresses=(OWNED, OTHER), plant="nonlinear", seed=2, speed=1.0, tcp_port=0)
    with EmulatorThread(config) as emu:
        yield emu


def board_state(emu: EmulatorThread, address: int) -> tuple[int, int, int]:
    """(mode, faults, device tick), read inside the emulator."""

    def read(e):
        board = e.bridge.boards[address]
        return board.mode, board.faults, e.bridge.tick_count

    return emu.call(read)


async def test_a_second_host_is_refused_while_the_first_holds_the_bridge(emulator: EmulatorThread) -> None:
    info = emulator.info
    assert info is not None and info.tcp is not None
    async with await BoardClient.connect(info.pty) as first:
        await first.configure_stream(1, [OWNED])
        received = first.telemetry(OWNED)
        for url in (info.tcp, info.tcp):  # a TCP host while the pty host holds the bridge, twice
            with pytest.raises(PortBusy, match="another host is connected"):
                await BoardClient.connect(url, attempts=2, reply_margin_s=0.05)
        # a second client of the same pty is one link to the emulator: the advisory lock refuses it
        with pytest.raises(PortBusy, match="busy"):
            await BoardClient.connect(info.pty, attempts=2, reply_margin_s=0.05)
        samples = [await received.get(timeout=2.0) for _ in range(50)]
        assert all(s.gap is None for s in samples[1:])  # the refused hosts cost the holder nothing
        assert first.telemetry_stats().samples_lost.get(OWNED, 0) == 0
    await asyncio.sleep(HOST_HOLD_TIMEOUT_MS / 1000 + 0.2)  # the holder is gone and has been silent
    async with await BoardClient.connect(info.tcp) as second:  # now another host may take the bridge
        assert (await second.identify(OWNED)).address == OWNED


OWNER = r"""
import asyncio, sys
from bench.client import BoardClient

async def main(url):
    client = await BoardClient.connect(url)
    await client.write(0x10, {"WATCHDOG_MS": int(sys.argv[2]), "PWM_OPEN_LOOP": 40, "MODE": 1})
    await client.claim([0x10], "owner process")
    print("holding", flush=True)
    await asyncio.sleep(60)

asyncio.run(main(sys.argv[1]))
"""


def test_a_board_goes_safe_within_its_watchdog_when_its_owner_process_is_killed(
    emulator: EmulatorThread,
) -> None:
    info = emulator.info
    assert info is not None
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-c", OWNER, info.pty, str(WATCHDOG_MS)]
    owner = subprocess.Popen(argv, stdout=subprocess.PIPE, env=env, text=True)
    try:
        assert owner.stdout is not None and owner.stdout.readline().strip() == "holding"
        other_before = emulator.call(lambda e: e.bridge.boards[OTHER].regs.read(range(0x10, 0x37)))
        time.sleep(3 * WATCHDOG_MS / 1000)  # three watchdog periods: the owner keeps the board running
        mode, faults, _ = board_state(emulator, OWNED)
        assert (mode, faults) == (Mode.OPEN_LOOP, 0)
        owner.send_signal(signal.SIGKILL)
        owner.wait(5)
        _, _, killed_at = board_state(emulator, OWNED)
        deadline = time.monotonic() + 5.0
        while True:
            mode, faults, tick = board_state(emulator, OWNED)
            if mode == Mode.IDLE:
                break
            assert time.monotonic() < deadline, "the board kept running after its owner died"
            time.sleep(0.002)
    finally:
        owner.kill()
        owner.wait()
    assert faults & FaultBit.WATCHDOG
    # the last KeepAlive came before the kill; the trip is WATCHDOG_TICKS after it (and observed a few
    # ticks later by this poll): never a full watchdog period more after the kill
    assert tick - killed_at <= WATCHDOG_TICKS + 3, f"{tick - killed_at} ticks after the kill"
    mode, faults, _ = board_state(emulator, OTHER)
    assert (mode, faults) == (Mode.IDLE, 0)
    assert emulator.call(lambda e: e.bridge.boards[OTHER].regs.read(range(0x10, 0x37))) == other_before
