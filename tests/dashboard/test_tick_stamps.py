"""The emulator's --tick-stamps side channel, from which the dashboard benchmark measures tick-to-screen:
every tick a host receives telemetry of was stamped before the host received it; the wire is unchanged."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

from bench.client import BoardClient
from bench.launcher import start_builtin_emulator
from emulator.devicetime.stamps import read_tick_stamps


async def test_every_streamed_tick_is_stamped_before_the_host_receives_it(tmp_path: Path) -> None:
    path = tmp_path / "ticks.bin"
    received: list[tuple[int, float]] = []
    async with (
        start_builtin_emulator(boards=2, speed=1.0, extra_args=("--tick-stamps", str(path))) as (url, handle),
        await BoardClient.connect(url) as client,
    ):
        await client.configure_stream(1, handle.boards)
        telemetry = client.telemetry(handle.boards[-1])
        while len(received) < 150:
            sample = await telemetry.get(5.0)
            received.append((sample.tick, time.time()))
        telemetry.close()
        await client.configure_stream(0, [])
    stamps = read_tick_stamps(path)  # complete once the emulator stopped (it writes them once a second)
    ticks = sorted(stamps)
    assert ticks == list(range(ticks[0], ticks[-1] + 1))  # one stamp per tick, none skipped
    assert all(stamps[a] <= stamps[b] for a, b in itertools.pairwise(ticks))
    assert all(tick in stamps and stamps[tick] <= at for tick, at in received)  # stamped, then received
    assert [t for t, _ in received] == list(range(received[0][0], received[0][0] + 150))  # the stream as ever
