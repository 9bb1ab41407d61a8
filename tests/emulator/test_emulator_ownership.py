"""One host in charge, any number watching: a second host reads but its commands are refused naming the
holder, observers have streams of their own and never feed a watchdog, a lone delimiter claims nothing, a
board whose owner process is killed goes safe within its watchdog time, and the other boards are
untouched."""

from __future__ import annotations

import asyncio
import itertools
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from helpers.processes import emulator_process

from bench.client import BoardClient
from bench.errors import PortBusy, UsageError
from emulator.app import EmulatorThread
from emulator.config import EmulatorConfig
from protocol.constants import TICK_PERIOD_S, FaultBit, Mode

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


@pytest.fixture
def announced() -> Iterator[dict[str, Any]]:
    """An emulator process (real time, a pty and a TCP port) that announces itself, as users start one:
    programs then know which of its URLs are one port, and name the program that holds it."""
    with emulator_process(("--tcp", "0"), boards=2, seed=2, speed=1.0) as info:
        yield info


async def test_a_second_host_reads_but_cannot_command_while_the_first_holds_the_bridge(
    announced: dict[str, Any],
) -> None:
    pty, tcp = announced["pty"], announced["tcp"]
    async with await BoardClient.connect(pty) as first:
        await first.configure_stream(1, [OWNED])
        received = first.telemetry(OWNED)
        for _ in range(2):  # a TCP host while the pty host holds the bridge, twice
            async with await BoardClient.connect(tcp, attempts=2, reply_margin_s=0.05) as second:
                assert (await second.identify(OWNED)).address == OWNED  # reads are served
                assert (await second.read(OWNED, ["MODE"]))["MODE"] == Mode.IDLE
                with pytest.raises(PortBusy, match="another host holds the bridge") as refused:
                    await second.write(OWNED, {"PWM_OPEN_LOOP": 10})
                assert f"pid {os.getpid()}" in str(refused.value)  # the holder is named: this process
        # a second client of the same pty is one link to the emulator: the advisory lock refuses it
        with pytest.raises(PortBusy, match="busy"):
            await BoardClient.connect(pty, attempts=2, reply_margin_s=0.05)
        samples = [await received.get(timeout=2.0) for _ in range(50)]
        assert all(s.gap is None for s in samples[1:])  # the other hosts cost the holder nothing
        assert first.telemetry_stats().samples_lost.get(OWNED, 0) == 0
        assert (await first.read(OWNED, ["PWM_OPEN_LOOP"]))["PWM_OPEN_LOOP"] == 0  # nothing written
    # the holder has let go; its pty cannot say it left, so the bridge's hold clears 2 s after its last
    # frame: the next host's first command waits for that (its record says the holder has gone) and works
    async with await BoardClient.connect(tcp) as second:
        await second.write(OWNED, {"PWM_OPEN_LOOP": 10})
        assert second.notices and "frees it" in second.notices[0]
        assert (await second.read(OWNED, ["PWM_OPEN_LOOP"]))["PWM_OPEN_LOOP"] == 10


async def test_observers_watch_with_streams_of_their_own_and_never_command(emulator: EmulatorThread) -> None:
    info = emulator.info
    assert info is not None and info.observe is not None
    async with await BoardClient.connect(info.pty) as owner:
        await owner.write(
            OWNED, {"WATCHDOG_MS": WATCHDOG_MS, "PWM_OPEN_LOOP": 30, "MODE": int(Mode.OPEN_LOOP)}
        )
        await owner.claim([OWNED], "test owner")
        watchers = [await BoardClient.connect(info.observe, observer=True) for _ in range(3)]
        try:
            streams = []
            for period, watcher in zip((1, 2, 5), watchers, strict=True):
                streams.append(watcher.telemetry(OWNED))
                await watcher.configure_stream(period, [OWNED])
            for period, stream in zip((1, 2, 5), streams, strict=True):
                got = [await stream.get(timeout=2.0) for _ in range(10)]
                assert all(b.tick - a.tick == period for a, b in itertools.pairwise(got))
                assert all(s.mode == Mode.OPEN_LOOP for s in got)
            with pytest.raises(UsageError, match="observes"):
                await watchers[0].write(OWNED, {"MODE": 0})
            assert owner.stream_period_ticks == 0  # the owner's own stream is untouched (none)
            # an observer's reads never feed the watchdog: with the owner's feeding stopped, the board
            # trips within its watchdog although three observers read it all the time
            await owner.release([OWNED], "test owner")
            deadline = time.monotonic() + 5.0
            while (await watchers[1].read(OWNED, ["MODE"]))["MODE"] != Mode.IDLE:
                for watcher in watchers:
                    await watcher.read(OWNED, ["POSITION", "FAULTS"])
                assert time.monotonic() < deadline, "observers' reads kept the board running"
            faults = int((await watchers[2].read(OWNED, ["FAULTS"]))["FAULTS"])
            assert faults & FaultBit.WATCHDOG
        finally:
            for watcher in watchers:
                await watcher.close()


async def test_a_lone_delimiter_or_a_read_claims_nothing(emulator: EmulatorThread) -> None:
    info = emulator.info
    assert info is not None and info.tcp is not None
    _reader, writer = await asyncio.open_connection("127.0.0.1", int(info.tcp.rsplit(":", 1)[1]))
    try:
        writer.write(b"\x00")  # what the docs recommend sending first, to flush a partial frame
        await writer.drain()
        async with await BoardClient.connect(info.tcp) as reading:
            await reading.read(OWNED, ["MODE"])
            async with await BoardClient.connect(info.pty) as commanding:  # at once, within 2 s
                await commanding.write(OWNED, {"PWM_OPEN_LOOP": 5})
    finally:
        writer.close()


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
