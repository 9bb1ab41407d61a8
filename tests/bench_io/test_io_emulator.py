"""BoardClient against the real emulator subprocess over a real pty: identity, registers in engineering
units, refused writes, retries under injected link faults applied exactly once, telemetry with
lost-sample counting, tick-exact synchronised writes, the sync facade, and the store fed by telemetry."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers.processes import emulator_process

from bench.client import BoardClient, TelemetrySample
from bench.errors import DeviceError
from bench.store import RunStore, SampleWriter, run_metadata
from bench.sync import SyncBoardClient
from protocol.constants import (
    BRIDGE_ADDRESS,
    FIXTURE_ADDRESS,
    MAX_TELEMETRY_SAMPLES,
    PROTOCOL_MAJOR,
    Capability,
    DeviceKind,
    ErrorCode,
    Mode,
    TimeMode,
)
from protocol.registers import registers

BOARD = 0x10
ROBUST = {"attempts": 10, "backoff": 1.0, "reply_margin_s": 0.05}
"""Client settings for runs with injected link faults: many quick retries."""


@pytest.fixture(scope="module")
def port() -> Iterator[str]:
    with emulator_process() as info:
        assert info["boards"] == [BOARD]
        yield info["pty"]


async def _idle(client: BoardClient) -> None:
    """Leave the board idle, faults cleared, stream off, link clean (tests share one emulator)."""
    await client.write(FIXTURE_ADDRESS, {"LINK_DROP_PPM": 0, "LINK_BER_PPM": 0})
    await client.write(BOARD, {"MODE": int(Mode.IDLE)})
    await client.write(BOARD, {"CLEAR_FAULTS": 0xFF})
    await client.configure_stream(0, [])
    await client.run_until_tick(
        await client.device_tick() + 1
    )  # the endpoint applies fault settings per tick


async def test_identify_every_device_kind(port: str) -> None:
    async with await BoardClient.connect(port) as client:
        assert client.time_mode is TimeMode.LOCKSTEP
        assert client.link_kind == "asyncio-serial"
        bridge = await client.identify(BRIDGE_ADDRESS)
        board = await client.identify(BOARD)
        assert bridge.kind is DeviceKind.BRIDGE and board.kind is DeviceKind.ACTUATOR
        assert board.protocol[0] == PROTOCOL_MAJOR
        assert board.simulated and board.capabilities & Capability.POSITION_PFC
        assert await client.fixture_present()
        assert board.as_dict()["address"] == "0x10"


async def test_registers_in_engineering_units_and_snapshot(port: str) -> None:
    async with await BoardClient.connect(port) as client:
        await _idle(client)
        await client.write(BOARD, {"POSITION_SETPOINT": 123.45, "KS": 0.5})
        values = await client.read(BOARD, ["POSITION_SETPOINT", "KS", "MODE"])
        raw = await client.read_raw(BOARD, ["POSITION_SETPOINT", "KS"])
        assert values["POSITION_SETPOINT"] == pytest.approx(123.45)
        assert values["KS"] == pytest.approx(0.5)
        assert raw == {"POSITION_SETPOINT": 12_345, "KS": 500}
        snapshot = await client.snapshot(BOARD)
        expected = {reg.name for reg in registers(DeviceKind.ACTUATOR) if reg.readable}
        assert set(snapshot) == expected and len(expected) > 11  # more than one ReadRequest
        assert snapshot["POSITION_SETPOINT"] == pytest.approx(123.45)


async def test_board_refusal_names_code_and_register_and_changes_nothing(port: str) -> None:
    async with await BoardClient.connect(port) as client:
        await _idle(client)
        await client.write(BOARD, {"POSITION_SETPOINT": 80.0})
        with pytest.raises(DeviceError) as info:
            # raw bypasses the bench's own range check: the board refuses the whole atomic write
            await client.write_raw(BOARD, {"POSITION_SETPOINT": 15_000, "PWM_LIMIT": 300})
        assert info.value.code == ErrorCode.OUT_OF_RANGE and info.value.register == "PWM_LIMIT"
        assert (await client.read(BOARD, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"] == pytest.approx(80.0)
        with pytest.raises(DeviceError) as info:
            await client.write_raw(BRIDGE_ADDRESS, {"BAUD": 9600})
        assert info.value.code == ErrorCode.READ_ONLY and info.value.register == "BAUD"


async def test_retries_under_link_faults_apply_each_grant_exactly_once(port: str) -> None:
    grants = 60
    async with await BoardClient.connect(port, **ROBUST) as client:
        await _idle(client)
        start = await client.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
        await client.write(FIXTURE_ADDRESS, {"LINK_DROP_PPM": 8_000})  # ~10 % of frames each way
        for _ in range(grants):
            await client.grant_ticks(1)
        await client.write(FIXTURE_ADDRESS, {"LINK_DROP_PPM": 0})
        await client.grant_ticks(1)  # the endpoint picks up the new fault setting before the next tick
        end = await client.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
        granted = grants + 1
        run = end["TICK"] - start["TICK"] + end["CREDIT_REMAINING"] - start["CREDIT_REMAINING"]
        assert run == granted  # every grant landed once: none lost, none applied twice
        assert client.request_stats.retries > 0  # the faults really forced retries


async def test_sync_write_lands_at_the_scheduled_tick(port: str) -> None:
    async with await BoardClient.connect(port) as client:
        await _idle(client)
        await client.write(BOARD, {"POSITION_SETPOINT": 100.0, "MODE": int(Mode.POSITION)})
        async with client.telemetry(BOARD) as stream:
            now = await client.configure_stream(1, [BOARD])
            at = now + 20
            await client.sync_write({BOARD: {"POSITION_SETPOINT": 110.0}}, at_tick=at)
            await client.run_until_tick(at + 10)
            samples = [await stream.get(5.0) for _ in range(at + 10 - now)]
        changed = [s.tick for s in samples if s.setpoint == pytest.approx(110.0)]
        assert changed[0] == at
        assert all(s.setpoint == pytest.approx(100.0) for s in samples if s.tick < at)
        assert [s.tick for s in samples] == list(range(now, at + 10))
        with pytest.raises(DeviceError) as info:
            await client.sync_write({BOARD: {"POSITION_SETPOINT": 90.0}}, at_tick=at)
        assert info.value.code == ErrorCode.TOO_LATE
        await _idle(client)


def _check_gaps(samples: list[TelemetrySample]) -> int:
    """Every jump in ticks is explained by the gap on the sample after it; return the samples lost."""
    lost = 0
    for before, after in itertools.pairwise(samples):
        missing = after.tick - before.tick - 1
        if missing:
            assert after.gap is not None
            assert (after.gap.first_tick, after.gap.last_tick) == (before.tick + 1, after.tick - 1)
            assert after.gap.link_lost == missing and after.gap.dropped == 0
            lost += missing
        else:
            assert after.gap is None
    return lost


async def test_telemetry_counts_samples_lost_on_a_faulty_link_and_stores_the_gaps(
    port: str, tmp_path: Path
) -> None:
    ticks = 1500
    db = tmp_path / "faulty.db"
    async with await BoardClient.connect(port, **ROBUST) as client:
        await _idle(client)
        store = RunStore.create(db)
        start = await client.device_tick()
        run_id = store.start_run(
            "faulty-link", run_metadata(port=port, boards={}), tick_s=client.tick_s, start_tick=start
        )
        writer = SampleWriter(db, run_id, tick_s=client.tick_s, start_tick=start)
        async with client.telemetry(BOARD) as stream:
            await client.configure_stream(1, [BOARD])
            await client.write(FIXTURE_ADDRESS, {"LINK_DROP_PPM": 3_000})
            await client.run_until_tick(start + ticks)
            await client.write(FIXTURE_ADDRESS, {"LINK_DROP_PPM": 0})
            await client.configure_stream(0, [])
            await client.run_until_tick(await client.device_tick() + 2)
            samples: list[TelemetrySample] = []
            while (sample := stream.get_nowait()) is not None:
                samples.append(sample)
                writer.add(sample)
        writer.close()
        stats = client.telemetry_stats()
    lost = _check_gaps(samples)
    assert lost > 0  # the faults did cost samples...
    assert len(samples) > ticks // 2  # ...but most arrived
    assert stats.samples_lost.get(BOARD, 0) >= lost
    # one board: whole frames of at most MAX_TELEMETRY_SAMPLES ticks each (TELEMETRY_BATCH), so the
    # sequence numbers agree with the ticks lost
    assert stats.frames_lost * MAX_TELEMETRY_SAMPLES >= lost
    with RunStore.open(db) as reopened:
        assert reopened.sample_count(run_id) == len(samples)
        stored = reopened.gaps(run_id)
        assert sum(g.lost_samples for g in stored) == lost and all(g.dropped == 0 for g in stored)
        assert reopened.run(run_id).status == "started"


def test_sync_facade_collects_consecutive_samples_in_lockstep(port: str) -> None:
    with SyncBoardClient(port) as board:
        assert board.identify(BOARD).kind is DeviceKind.ACTUATOR
        board.write(BOARD, {"MODE": int(Mode.IDLE)})
        board.configure_stream(2, [BOARD])
        samples = board.collect(BOARD, 50)
        board.configure_stream(0, [])
    ticks = [s.tick for s in samples]
    assert len(ticks) == 50 and all(b - a == 2 for a, b in itertools.pairwise(ticks))
    assert all(s.gap is None for s in samples)


async def test_fixture_hangs_a_payload_and_clamps_the_rod(port: str) -> None:
    async with await BoardClient.connect(port) as client:
        await _idle(client)
        await client.set_payload_kg(BOARD, 3.0)
        await client.set_clamped(BOARD, True)
        state = await client.read(FIXTURE_ADDRESS, ["TARGET_BOARD", "PAYLOAD_G", "CLAMP"])
        assert state == {"TARGET_BOARD": BOARD, "PAYLOAD_G": pytest.approx(3.0), "CLAMP": 1}
        await client.set_payload_kg(BOARD, 0.0)
        await client.set_clamped(BOARD, False)
        state = await client.read(FIXTURE_ADDRESS, ["PAYLOAD_G", "CLAMP"])
        assert state == {"PAYLOAD_G": 0, "CLAMP": 0}
