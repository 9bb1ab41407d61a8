"""Hypothesis strategies for every protocol message (shared by the protocol tests)."""

from __future__ import annotations

from hypothesis import strategies as st

from protocol.constants import (
    ACTUATOR_ADDRESS_MAX,
    ACTUATOR_ADDRESS_MIN,
    BRIDGE_ADDRESS,
    FIXTURE_ADDRESS,
    GENERAL_CALL_ADDRESS,
    MAX_KEEPALIVE_BOARDS,
    MAX_READ_REGISTERS,
    MAX_STREAM_BOARDS,
    MAX_SYNC_ENTRIES,
    MAX_TELEMETRY_SAMPLES,
    MAX_WRITE_REGISTERS,
    ErrorCode,
)
from protocol.messages import (
    BoardSample,
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    KeepAlive,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import device_kind_for_address, wire_signed

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFF_FFFF)
i16 = st.integers(-0x8000, 0x7FFF)
actuator_addresses = st.integers(ACTUATOR_ADDRESS_MIN, ACTUATOR_ADDRESS_MAX)
device_addresses = st.one_of(st.just(BRIDGE_ADDRESS), st.just(FIXTURE_ADDRESS), actuator_addresses)
reply_addresses = st.one_of(st.just(GENERAL_CALL_ADDRESS), device_addresses)


def wire_values(address: int, register: int) -> st.SearchStrategy[int]:
    """Any value the register's 4-byte wire form carries (i32, or u32 for u32 registers)."""
    if wire_signed(device_kind_for_address(address), register):
        return st.integers(-(2**31), 2**31 - 1)
    return u32


@st.composite
def register_pairs(draw: st.DrawFn, address: int, max_size: int) -> list[tuple[int, int]]:
    registers = draw(st.lists(u8, min_size=1, max_size=max_size))
    return [(reg, draw(wire_values(address, reg))) for reg in registers]


@st.composite
def read_replies(draw: st.DrawFn) -> ReadReply:
    address = draw(device_addresses)
    return ReadReply(address, draw(u8), draw(register_pairs(address, MAX_READ_REGISTERS)))


@st.composite
def write_requests(draw: st.DrawFn) -> WriteRequest:
    address = draw(device_addresses)
    return WriteRequest(address, draw(u8), draw(register_pairs(address, MAX_WRITE_REGISTERS)))


@st.composite
def sync_writes(draw: st.DrawFn) -> SyncWrite:
    boards = draw(st.lists(st.one_of(actuator_addresses, u8), min_size=1, max_size=MAX_SYNC_ENTRIES))
    entries = []
    for board in boards:
        register = draw(u8)
        entries.append((board, register, draw(wire_values(board, register))))
    return SyncWrite(GENERAL_CALL_ADDRESS, draw(u8), draw(u32), entries)


board_samples = st.builds(BoardSample, u8, i16, i16, i16, i16, u8, u8, u8)
telemetry_samples = st.lists(board_samples, max_size=MAX_TELEMETRY_SAMPLES)
error_codes = st.one_of(st.sampled_from(list(ErrorCode)), st.integers(1, 0xFF))

messages = st.one_of(
    st.builds(IdentifyRequest, device_addresses, u8),
    st.builds(IdentifyReply, device_addresses, u8, u8, u8, u8, u8, u8, u8, u32, u16),
    st.builds(ReadRequest, device_addresses, u8, st.lists(u8, min_size=1, max_size=MAX_READ_REGISTERS)),
    read_replies(),
    write_requests(),
    st.builds(WriteReply, reply_addresses, u8, u32),
    st.builds(ErrorReply, reply_addresses, u8, error_codes, u8, u8),
    sync_writes(),
    st.builds(StreamConfig, st.just(BRIDGE_ADDRESS), u8, u16, st.lists(u8, max_size=MAX_STREAM_BOARDS)),
    st.builds(KeepAlive, st.just(BRIDGE_ADDRESS), u8, st.lists(u8, max_size=MAX_KEEPALIVE_BOARDS)),
    st.builds(
        Telemetry, st.just(BRIDGE_ADDRESS), u8, u32, st.lists(board_samples, max_size=MAX_TELEMETRY_SAMPLES)
    ),
)
"""Any valid message of any type."""
