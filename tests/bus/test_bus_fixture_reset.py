"""The fixture's RESET and MOUNTING registers, over the bridge's wire: a reset board and plant replay a
scenario exactly as new ones do, and the mounting the fixture reports is the plant's."""

from __future__ import annotations

import dataclasses

import pytest

from emulator.assembly import build_bridge
from emulator.bus.bridge import Bridge
from emulator.plant.physical_params import MechanicsParams, PhysicalParams
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, FIXTURE_ADDRESS, DeviceKind, ErrorCode, Mode, Mounting
from protocol.messages import (
    ErrorReply,
    Message,
    ReadReply,
    ReadRequest,
    StreamConfig,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name
from protocol.values import to_raw

FX = DeviceKind.FIXTURE


def a(name: str, kind: DeviceKind = DeviceKind.ACTUATOR) -> int:
    return by_name(name, kind).address


def exchange(bridge: Bridge, *requests: Message) -> list[Message]:
    bridge.receive_bytes(b"".join(encode(r) for r in requests))
    decoder = Decoder()
    return [e for frame in bridge.take_outgoing() for e in decoder.feed(frame)]  # type: ignore[misc]


def scenario(bridge: Bridge, board: int, seq: int) -> list[tuple[object, ...]]:
    """Position PFC-O to 120 mm with dead-zone compensation, then a 2 kg mass on the rod: the telemetry
    samples (everything but the tick and the sequence number)."""
    exchange(
        bridge,
        WriteRequest(
            board,
            seq,
            [
                (a("PWM_DEADZONE"), 40),
                (a("POSITION_SETPOINT"), to_raw("POSITION_SETPOINT", 120.0)),
                (a("MODE"), Mode.POSITION),
            ],
        ),
    )
    samples: list[tuple[object, ...]] = []
    for k in range(300):
        if k == 150:
            exchange(bridge, WriteRequest(FIXTURE_ADDRESS, seq + 1, [(a("PAYLOAD_G", FX), 2000)]))
        bridge.tick()
        for message in exchange(bridge):
            if isinstance(message, Telemetry):
                samples += [
                    (s.position_counts, s.force_count, s.pwm, s.setpoint, s.mode, s.faults)
                    for s in message.samples
                ]
    return samples


def vertical() -> PhysicalParams:
    return dataclasses.replace(PhysicalParams(), mechanics=MechanicsParams(mounting="vertical"))


def test_a_reset_board_and_plant_replay_the_scenario_of_new_ones() -> None:
    fresh = build_bridge(1, None, "nonlinear", seed=5, plant_params=vertical())
    (powered_up,) = exchange(fresh, ReadRequest(0x10, 2, [a("PWM_DEADZONE")]))
    exchange(fresh, StreamConfig(BRIDGE_ADDRESS, 1, 1, (0x10,)))
    first = scenario(fresh, 0x10, 10)
    assert len(first) == 300 and len({s[0] for s in first}) > 50  # the rod moved, and sagged under the mass
    # reset through the fixture: the same scenario again gives the same samples, bit for bit
    (ok,) = exchange(
        fresh, WriteRequest(FIXTURE_ADDRESS, 20, [(a("TARGET_BOARD", FX), 0x10), (a("RESET", FX), 1)])
    )
    assert isinstance(ok, WriteReply)
    (regs,) = exchange(
        fresh,
        ReadRequest(0x10, 21, [a("PWM_DEADZONE"), a("MODE")]),
    )
    (fixture,) = exchange(fresh, ReadRequest(FIXTURE_ADDRESS, 22, [a("PAYLOAD_G", FX), a("CLAMP", FX)]))
    # the scenario's PWM_DEADZONE 40 was never saved: the reset restores the board's saved (commissioned) one
    saved = powered_up.as_dict()[a("PWM_DEADZONE")]  # type: ignore[union-attr]
    assert saved != 40
    assert isinstance(regs, ReadReply) and regs.as_dict() == {a("PWM_DEADZONE"): saved, a("MODE"): Mode.IDLE}
    assert isinstance(fixture, ReadReply) and fixture.as_dict() == {a("PAYLOAD_G", FX): 0, a("CLAMP", FX): 0}
    assert scenario(fresh, 0x10, 30) == first


def test_reset_acts_on_the_target_board_only() -> None:
    bridge = build_bridge(2, None, "nonlinear", seed=1)
    (powered_up,) = exchange(bridge, ReadRequest(0x11, 6, [a("PWM_DEADZONE")]))
    exchange(bridge, WriteRequest(0x11, 1, [(a("PWM_DEADZONE"), 33)]))
    exchange(bridge, WriteRequest(0x10, 2, [(a("PWM_DEADZONE"), 44)]))
    exchange(bridge, WriteRequest(FIXTURE_ADDRESS, 3, [(a("TARGET_BOARD", FX), 0x11), (a("RESET", FX), 1)]))
    (r10,) = exchange(bridge, ReadRequest(0x10, 4, [a("PWM_DEADZONE")]))
    (r11,) = exchange(bridge, ReadRequest(0x11, 5, [a("PWM_DEADZONE")]))
    assert r10.as_dict() == {a("PWM_DEADZONE"): 44}  # type: ignore[union-attr]
    assert r11.as_dict() == powered_up.as_dict() != {a("PWM_DEADZONE"): 33}  # type: ignore[union-attr]


def test_reset_takes_only_the_value_one() -> None:
    bridge = build_bridge(1, None, "linear", seed=1)
    (refused,) = exchange(bridge, WriteRequest(FIXTURE_ADDRESS, 1, [(a("RESET", FX), 0)]))
    assert isinstance(refused, ErrorReply) and refused.code is ErrorCode.OUT_OF_RANGE


@pytest.mark.parametrize(
    ("mounting", "code"),
    [("horizontal", Mounting.HORIZONTAL), ("vertical", Mounting.VERTICAL_ROD_DOWN), ("vertical_rod_up", 2)],
)
def test_the_fixture_reports_the_mounting_of_the_target_boards_plant(mounting: str, code: int) -> None:
    params = dataclasses.replace(PhysicalParams(), mechanics=MechanicsParams(mounting=mounting))
    bridge = build_bridge(1, None, "nonlinear", seed=1, plant_params=params)
    (reply,) = exchange(bridge, ReadRequest(FIXTURE_ADDRESS, 1, [a("MOUNTING", FX)]))
    assert isinstance(reply, ReadReply) and reply.as_dict() == {a("MOUNTING", FX): int(code)}
    (refused,) = exchange(bridge, WriteRequest(FIXTURE_ADDRESS, 2, [(a("MOUNTING", FX), 0)]))
    assert isinstance(refused, ErrorReply) and refused.code is ErrorCode.READ_ONLY
