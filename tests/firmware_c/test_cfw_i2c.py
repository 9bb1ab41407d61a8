"""The I2C transactions of protocol/i2c.py in both firmwares: the C board answers every transaction, valid or
malformed, with the Python board's bytes, and the format's own encoders and decoders agree with the C."""

from __future__ import annotations

import struct
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.cfirmware.board import CBoard
from emulator.firmware.board import Board
from protocol import i2c
from protocol.c_header import render_c_header
from protocol.codec import decode_body, encode_body
from protocol.constants import DeviceKind, Mode
from protocol.i2c import Command
from protocol.messages import IdentifyRequest, ReadRequest, WriteRequest
from protocol.register_map import ACTUATOR_REGISTERS
from protocol.registers import by_name

ADDRESS = 0x10
WRITABLE = [r for r in ACTUATOR_REGISTERS if r.writable]
READABLE = [r.address for r in ACTUATOR_REGISTERS if r.name not in ("FIRMWARE_TARGET", "FIRMWARE_BUILD")]
"""Every register but the two that say which firmware answers (they differ by design)."""


class _Plant:
    position_counts = 10_000
    force_count = 124

    def step(self, duty: float) -> None:
        pass


@st.composite
def pairs(draw: st.DrawFn) -> list[tuple[int, int]]:
    chosen = draw(st.lists(st.sampled_from(WRITABLE), min_size=1, max_size=i2c.MAX_PAIRS))
    out = []
    for reg in chosen:
        value = draw(st.integers(reg.minimum - 1, reg.maximum + 1))
        out.append((reg.address, max(-(2**31), min(value, 2**31 - 1)) if reg.wire_signed else max(0, value)))
    return out


mode_pairs = st.sampled_from([[(by_name("MODE").address, m)] for m in Mode])
requests = st.one_of(
    st.builds(lambda s: IdentifyRequest(ADDRESS, s), st.integers(0, 255)),
    st.builds(
        lambda s, r: ReadRequest(ADDRESS, s, r),
        st.integers(0, 255),
        st.lists(st.sampled_from([*READABLE, 0x0F, 0xFE]), min_size=1, max_size=11),
    ),
    st.builds(lambda s, p: WriteRequest(ADDRESS, s, p), st.integers(0, 255), pairs()),
)
transactions = st.one_of(
    requests.map(lambda r: i2c.forward(encode_body(r))),
    pairs().map(lambda p: i2c.pack_pairs(Command.CHECK, DeviceKind.ACTUATOR, p)),
    st.one_of(pairs(), mode_pairs).map(lambda p: i2c.pack_pairs(Command.APPLY, DeviceKind.ACTUATOR, p)),
    st.sampled_from([i2c.SAMPLE_WRITE, i2c.FEED_WRITE, b""]),
    st.binary(max_size=i2c.MAX_TRANSFER),  # anything at all: malformed commands and truncated data
    requests.map(lambda r: bytearray(i2c.forward(encode_body(r)))).flatmap(
        lambda tx: st.integers(1, len(tx) - 1).map(lambda at: bytes(tx[:at]) + b"\xa5" + bytes(tx[at + 1 :]))
    ),  # a body damaged on the I2C hop: never executed
)
general_calls = st.one_of(
    st.sampled_from([i2c.TICK_CALL, i2c.STOP_CALL]),
    st.builds(i2c.lateness_call, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1), st.booleans()),
    st.binary(max_size=12),
)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(transactions.map(lambda t: ("tx", t)), general_calls.map(lambda g: ("gc", g))), max_size=30
    )
)
def test_the_c_board_answers_every_transaction_with_the_python_board_s_bytes(steps: list) -> None:
    python, c = Board(ADDRESS, registers={"WATCHDOG_MS": 0}), CBoard(ADDRESS, registers={"WATCHDOG_MS": 0})
    plant = _Plant()
    for board in (python, c):
        board.observe(plant)  # type: ignore[arg-type]
    for kind, data in steps:
        if kind == "tx":
            assert c.i2c_transfer(data) == python.i2c_transfer(data), data.hex()
        else:
            due = python.i2c_general_call(data)
            assert c.i2c_general_call(data) == due, data.hex()
            if due:
                python.tick(plant)  # type: ignore[arg-type]
                c.tick(plant)  # type: ignore[arg-type]
        assert c.sample() == python.sample()


def test_the_answers_have_the_documented_layout() -> None:
    board = Board(ADDRESS)
    board.observe(_Plant())  # type: ignore[arg-type]
    sample = board.i2c_transfer(i2c.SAMPLE_WRITE)
    assert sample[0] == 12 and struct.unpack(">BhhhhBBB", sample[1:]) == tuple(board.sample())
    reply = decode_body(
        i2c.answer_data(board.i2c_transfer(i2c.forward(encode_body(IdentifyRequest(ADDRESS, 7)))))
    )
    assert reply == board.identify(7)
    write = [(by_name("PWM_LIMIT").address, 300)]  # out of range
    assert i2c.read_write_result(
        board.i2c_transfer(i2c.pack_pairs(Command.CHECK, DeviceKind.ACTUATOR, write))
    ) == (
        3,
        by_name("PWM_LIMIT").address,
    )
    assert board.i2c_transfer(i2c.FEED_WRITE) == b"" and board.i2c_transfer(b"") == b""
    assert i2c.read_lateness(i2c.lateness_call(-5, 2**40, True)) == (0, 2**32 - 1, True)
    assert (
        i2c.unpack_pairs(DeviceKind.ACTUATOR, i2c.pack_pairs(Command.APPLY, DeviceKind.ACTUATOR, write)[1:])
        == write
    )


def test_the_header_carries_every_command() -> None:
    header = render_c_header()
    for command in Command:
        assert f"#define PNEUMO_I2C_{command.name} 0x{int(command):02X}u" in header


def test_docs_protocol_md_lists_every_command_with_its_code() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text(encoding="utf-8")
    section = doc.split("## Between the bridge and the boards (I2C)")[1].split("\n## ")[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and "`0x" in line]
    listed = {line.split("|")[1].strip(): int(line.split("`")[1], 16) for line in rows}
    assert listed == {command.name: int(command) for command in Command}
