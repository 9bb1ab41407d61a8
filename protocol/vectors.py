"""Test vectors: one message of each type and its exact wire bytes (hex, delimiter included).

These are the specification's examples: docs/protocol.md prints them (generated), the self-check and the
tests verify the encoder produces exactly these bytes and the decoder gives back exactly these messages,
and the C header test checks a C encoder produces the WriteRequest vector. Do not regenerate them from the
encoder: a change here is a wire-format change (bump the protocol version).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from protocol.constants import Capability, DeviceKind, ErrorCode
from protocol.messages import (
    BoardSample,
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    KeepAlive,
    Message,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name


@dataclass(frozen=True, slots=True)
class TestVector:
    """A named message and its wire bytes as lowercase hex."""

    __test__ = False  # not a pytest test class
    name: str
    message: Message
    wire_hex: str
    note: str = ""

    @property
    def wire(self) -> bytes:
        """The wire bytes."""
        return bytes.fromhex(self.wire_hex)


def _actuator(name: str) -> int:
    return by_name(name, DeviceKind.ACTUATOR).address


def _bridge(name: str) -> int:
    return by_name(name, DeviceKind.BRIDGE).address


MODE = _actuator("MODE")
POSITION_SETPOINT = _actuator("POSITION_SETPOINT")
FORCE_SETPOINT = _actuator("FORCE_SETPOINT")
BOARD_CAPABILITIES: Final = int(
    Capability.POSITION_PFC
    | Capability.FORCE_PFC
    | Capability.COMPLIANCE
    | Capability.EXCITATION
    | Capability.OFFSET_FREE
    | Capability.SIMULATED
)

VECTORS: Final[tuple[TestVector, ...]] = (
    TestVector("IdentifyRequest", IdentifyRequest(0x10, 0x01), "0410010103649900", "no payload: length 0."),
    TestVector(
        "IdentifyReply",
        IdentifyReply(0x10, 0x01, 2, 0, int(DeviceKind.ACTUATOR), 0, 1, 0, 0x0000_1001, BOARD_CAPABILITIES),
        "061081010c02020102010101071001011feb8300",
        "protocol 2.0, actuator, firmware 0.1.0, board id 0x1001; zeros in the body are stuffed.",
    ),
    TestVector(
        "ReadRequest",
        ReadRequest(0x10, 0x02, (MODE, POSITION_SETPOINT)),
        "091002020210130dc100",
        "read MODE and POSITION_SETPOINT.",
    ),
    TestVector(
        "ReadReply",
        ReadReply(0x10, 0x02, ((MODE, 2), (POSITION_SETPOINT, 10_000))),
        "061082020a10010103021301052710d3cd00",
        "MODE = 2 (position), POSITION_SETPOINT = 10000 (100.00 mm).",
    ),
    TestVector(
        "WriteRequest",
        WriteRequest(0x10, 0x03, ((MODE, 2), (POSITION_SETPOINT, 15_000))),
        "061003030a10010103021301053a9845d400",
        "MODE = 2 and POSITION_SETPOINT = 15000 (150.00 mm), atomically. The C header test encodes this.",
    ),
    TestVector(
        "WriteReply", WriteReply(0x10, 0x03, 1234), "0510830304010504d2e01300", "acknowledged at tick 1234."
    ),
    TestVector(
        "ErrorReply",
        ErrorReply(0x10, 0x04, ErrorCode.OUT_OF_RANGE, POSITION_SETPOINT),
        "0a108e0403031310625200",
        "OUT_OF_RANGE on POSITION_SETPOINT of board 0x10.",
    ),
    TestVector(
        "SyncWrite",
        SyncWrite(0x00, 0x05, 500, ((0x10, POSITION_SETPOINT, 12_000), (0x11, FORCE_SETPOINT, -5_000))),
        "0104040510010501f41013010b2ee01114ffffec78ee5a00",
        "at tick 500: board 0x10 position 120.00 mm, board 0x11 force -50.00 N (two's complement).",
    ),
    TestVector(
        "StreamConfig",
        StreamConfig(0x01, 0x06, 1, (0x10, 0x11)),
        "050105060406011011c20100",
        "every tick, boards 0x10 and 0x11.",
    ),
    TestVector(
        "KeepAlive",
        KeepAlive(0x01, 0x09, (0x10, 0x11)),
        "09010609021011e5be00",
        "feed the watchdogs of boards 0x10 and 0x11 only.",
    ),
    TestVector(
        "Telemetry",
        Telemetry(
            0x01,
            0x07,
            500,
            (
                BoardSample(0x10, 12_000, -12, 87, 12_000, 2, 0x21, 0),
                BoardSample(0x11, 9_876, 40, -255, -5_000, 3, 0x23, 0),
            ),
        ),
        "050190071c010801f4102ee0fff406572ee00221041126940828ff01ec780323034f6e00",
        "stream frame 7 at tick 500, two board-samples.",
    ),
    TestVector(
        "ReadReply (u32)",
        ReadReply(0x01, 0x08, ((_bridge("TICK"), 0xFFFF_FFF0), (_bridge("CRC_ERRORS"), 3))),
        "0b0182080a05fffffff00a01010403930500",
        "bridge TICK = 4294967280: a u32 register travels unsigned.",
    ),
)
"""Every message type at least once."""
