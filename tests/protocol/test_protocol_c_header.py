"""The generated C header (wire protocol 2) compiles with -Wall -Werror -std=c99, its encoder matches the
Python one, and its decoder refuses what protocol 2 refuses: a protocol 1 frame (no final XOR in its CRC) and
a frame that lost a byte but kept a matching CRC (the length byte)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from protocol import cobs
from protocol.c_header import render_c_header
from protocol.codec import encode, encode_body
from protocol.constants import CRC_CHECK
from protocol.crc import crc16
from protocol.legacy import identify_request_v1
from protocol.messages import SyncWrite, WriteRequest
from protocol.registers import by_name
from protocol.vectors import VECTORS, TestVector

SOURCE = Path(__file__).parent / "c" / "encode_frames.c"
CFLAGS = ["-Wall", "-Wextra", "-Werror", "-std=c99", "-pedantic"]


@pytest.fixture(scope="module")
def program(tmp_path_factory: pytest.TempPathFactory) -> Path:
    compiler = shutil.which("cc")
    assert compiler is not None, "the system C compiler `cc` is required for this test (apt-get install gcc)"
    build = tmp_path_factory.mktemp("c_header")
    (build / "pneumo_protocol.h").write_text(render_c_header(), encoding="utf-8")
    binary = build / "encode_frames"
    result = subprocess.run([compiler, *CFLAGS, "-I", str(build), "-o", str(binary), str(SOURCE)],
                            capture_output=True, text=True, check=False)  # fmt: skip
    assert result.returncode == 0, f"compilation failed:\n{result.stderr}"
    return binary


def run(program: Path, *args: str) -> list[str]:
    result = subprocess.run([str(program), *args], capture_output=True, text=True, check=True)
    return result.stdout.split()


def test_c_encoder_bytes_equal_the_python_encoder(program: Path) -> None:
    mode, setpoint, force = (by_name(n).address for n in ("MODE", "POSITION_SETPOINT", "FORCE_SETPOINT"))
    write = WriteRequest(0x10, 3, [(mode, 2), (setpoint, 15_000)])
    sync = SyncWrite(0x00, 5, 500, [(0x10, setpoint, 12_000), (0x11, force, -5_000)])
    lines = run(program, VECTORS[0].wire_hex)
    assert lines[0] == encode(write).hex()
    assert lines[1] == encode(sync).hex()
    assert int(lines[2], 16) == CRC_CHECK
    assert lines[4] == "-5000"


@pytest.mark.parametrize("vector", VECTORS, ids=[v.name for v in VECTORS])
def test_c_decoder_accepts_every_python_frame(program: Path, vector: TestVector) -> None:
    assert run(program, vector.wire_hex)[3] == encode_body(vector.message).hex()


def test_c_decoder_rejects_a_corrupted_frame(program: Path) -> None:
    wire = bytearray(VECTORS[4].wire)
    wire[3] ^= 0x40
    assert run(program, wire.hex())[3] == "invalid"


def test_c_decoder_refuses_protocol_1_and_length_mismatch_frames(program: Path) -> None:
    assert run(program, identify_request_v1(0x10, 1).hex())[3] == "invalid"  # CRC-16/CCITT-FALSE framing
    # a body whose CRC is intact but whose length byte says one payload byte more than it carries
    body = bytes((0x10, 0x02, 0x07, 0x02, 0x10))
    body += crc16(body).to_bytes(2, "big")
    assert run(program, (cobs.encode(body) + b"\x00").hex())[3] == "invalid"
    fixed = bytes((0x10, 0x02, 0x07, 0x01, 0x10))
    fixed += crc16(fixed).to_bytes(2, "big")
    assert run(program, (cobs.encode(fixed) + b"\x00").hex())[3] == fixed.hex()


def test_header_is_what_the_cli_prints() -> None:
    result = subprocess.run([sys.executable, "-m", "protocol.export", "c-header"],
                            capture_output=True, text=True, check=True)  # fmt: skip
    assert result.stdout == render_c_header()
    assert "#define PNEUMO_ACT_POSITION_SETPOINT 0x13u" in result.stdout
    assert "#define PNEUMO_ERR_OUT_OF_RANGE 0x03u" in result.stdout
    assert "#define PNEUMO_PROTOCOL_MAJOR 2" in result.stdout
    assert "#define PNEUMO_CRC_XOROUT 0xFFFFu" in result.stdout
    assert "#define PNEUMO_CRC_RESIDUE 0x1D0Fu" in result.stdout
