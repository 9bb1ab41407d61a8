"""Lockstep grants lost on the link, with a window of requests in flight: the bench grants their ticks
again and the run completes. A TCP relay between the bench and the emulator drops the first attempt of
chosen CREDIT_TICKS writes (the requests after it make its retry unsafe, so it ends unanswered). Before
the executor settled ended grants while it waited, lost grants worth the lookahead left the device short
of its credit and the executor read TICK forever (the faulty-link campaign's timeouts in CI: here the
ten lost grants hung, within the test's 60 s)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from helpers.processes import emulator_process

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import REQUEST_WINDOW, run_campaign
from bench.store import RunStore
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, DeviceKind
from protocol.messages import WriteRequest
from protocol.registers import by_name

CREDIT = by_name("CREDIT_TICKS", DeviceKind.BRIDGE).address

CAMPAIGN = """
[campaign]
name = "grants"
seed = 2
[columns.experiment]
plant = "nonlinear"
calibrate_valves = false
[device]
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 80.0
target_mm = 120.0
pre_s = 0.3
duration_s = 1.0
settle_s = 0.5
"""


class GrantDropper:
    """Relays host -> device frames, dropping the first attempt of the listed CREDIT_TICKS writes (counted
    from 1); device -> host bytes pass untouched."""

    def __init__(self, upstream: tuple[str, int], drop: set[int]) -> None:
        self.upstream = upstream
        self.drop = drop
        self.grants = 0
        self.dropped: list[int] = []
        self._seen: set[int] = set()

    async def serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        up_reader, up_writer = await asyncio.open_connection(*self.upstream)

        async def down() -> None:
            while data := await up_reader.read(4096):
                writer.write(data)
                await writer.drain()

        pump = asyncio.ensure_future(down())
        decoder = Decoder()
        try:
            while data := await reader.read(4096):
                for message in decoder.feed(data):
                    if self._drops(message):
                        continue
                    up_writer.write(encode(message))
                await up_writer.drain()
        finally:
            pump.cancel()
            up_writer.close()
            writer.close()

    def _drops(self, message: object) -> bool:
        if not (
            isinstance(message, WriteRequest)
            and message.address == BRIDGE_ADDRESS
            and any(address == CREDIT for address, _ in message.writes)
        ):
            return False
        if message.seq in self._seen:  # a retry of a grant already counted
            return False
        self._seen.add(message.seq)
        self.grants += 1
        if self.grants in self.drop:
            self.dropped.append(message.seq)
            return True
        return False


@pytest.mark.parametrize("drop", [set(range(3, 7)), set(range(2, 12)), {4, 5, 6}])
def test_a_lost_grant_is_granted_again_and_the_run_completes(tmp_path: Path, drop: set[int]) -> None:
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    spec = load_campaign(tmp_path / "c.toml")
    with emulator_process(("--tcp", "0")) as info:
        host, port = info["tcp"].removeprefix("socket://").rsplit(":", 1)
        relay = GrantDropper((host, int(port)), drop)

        async def go():
            server = await asyncio.start_server(relay.serve, "127.0.0.1", 0)
            url = f"socket://127.0.0.1:{server.sockets[0].getsockname()[1]}"
            results = ResultsDir.create(tmp_path / "out", spec, None)
            try:
                return results, await asyncio.wait_for(
                    run_campaign(spec, results, port=url, report=False, window=REQUEST_WINDOW), 60
                )
            finally:
                server.close()

        results, result = asyncio.run(go())
    assert len(relay.dropped) == len(drop)  # the grants were really lost
    assert result.failures == [] and result.runs_done == 1
    (run,) = spec.runs()
    with RunStore.open(results.db_path(run)) as store:
        (info_,) = store.runs()
        lost = sum(g.lost_samples for g in store.gaps(info_.run_id))
        assert info_.status == "completed"
        assert store.sample_count(info_.run_id) + lost == run.plan().record.duration
