"""Hypothesis strategies of every protocol message, for the C codec tests."""

from __future__ import annotations

from hypothesis import strategies as st

from protocol import constants as k
from protocol import messages as m
from protocol.registers import device_kind_for_address, wire_signed

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFF_FFFF)
i16 = st.integers(-0x8000, 0x7FFF)
actuators = st.integers(k.ACTUATOR_ADDRESS_MIN, k.ACTUATOR_ADDRESS_MAX)
devices = st.one_of(st.just(k.BRIDGE_ADDRESS), st.just(k.FIXTURE_ADDRESS), actuators)
reply_addresses = st.one_of(st.just(k.GENERAL_CALL_ADDRESS), devices)
registers = st.one_of(u8, st.sampled_from([0x05, 0x08, 0x10, 0x13, 0x14, 0x40, 0x49]))


def value_for(address: int, register: int) -> st.SearchStrategy[int]:
    if wire_signed(device_kind_for_address(address), register):
        return st.integers(-(2**31), 2**31 - 1)
    return u32


@st.composite
def pairs(draw: st.DrawFn, address: int) -> list[tuple[int, int]]:
    regs = draw(st.lists(registers, min_size=1, max_size=k.MAX_READ_REGISTERS))
    return [(r, draw(value_for(address, r))) for r in regs]


@st.composite
def read_replies(draw: st.DrawFn) -> m.ReadReply:
    address = draw(devices)
    return m.ReadReply(address, draw(u8), draw(pairs(address)))


@st.composite
def write_requests(draw: st.DrawFn) -> m.WriteRequest:
    address = draw(devices)
    return m.WriteRequest(address, draw(u8), draw(pairs(address)))


@st.composite
def sync_writes(draw: st.DrawFn) -> m.SyncWrite:
    boards = draw(st.lists(st.one_of(actuators, u8), min_size=1, max_size=k.MAX_SYNC_ENTRIES))
    entries = []
    for board in boards:
        reg = draw(registers)
        entries.append((board, reg, draw(value_for(board, reg))))
    return m.SyncWrite(k.GENERAL_CALL_ADDRESS, draw(u8), draw(u32), entries)


samples = st.builds(m.BoardSample, u8, i16, i16, i16, i16, u8, u8, u8)
error_codes = st.integers(1, 0xFF)

messages = st.one_of(
    st.builds(m.IdentifyRequest, devices, u8),
    st.builds(m.IdentifyReply, devices, u8, u8, u8, u8, u8, u8, u8, u32, u16),
    st.builds(m.ReadRequest, devices, u8, st.lists(u8, min_size=1, max_size=k.MAX_READ_REGISTERS)),
    read_replies(),
    write_requests(),
    st.builds(m.WriteReply, reply_addresses, u8, u32),
    st.builds(m.ErrorReply, reply_addresses, u8, error_codes, u8, u8),
    sync_writes(),
    st.builds(m.StreamConfig, st.just(k.BRIDGE_ADDRESS), u8, u16, st.lists(u8, max_size=k.MAX_STREAM_BOARDS)),
    st.builds(
        m.Telemetry, st.just(k.BRIDGE_ADDRESS), u8, u32, st.lists(samples, max_size=k.MAX_TELEMETRY_SAMPLES)
    ),
    st.builds(m.KeepAlive, st.just(k.BRIDGE_ADDRESS), u8, st.lists(u8, max_size=k.MAX_KEEPALIVE_BOARDS)),
)
"""Any valid message of any type."""
