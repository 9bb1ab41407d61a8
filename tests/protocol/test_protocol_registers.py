"""The register map: table invariants, lookups, access and range checks, fixed-point conversion."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import constants as k
from protocol.codec import encode
from protocol.constants import Access, DeviceKind, ErrorCode
from protocol.errors import RegisterError
from protocol.messages import ReadReply, WriteRequest
from protocol.register_map import GAIN_BANKS, REGISTER_TABLES
from protocol.register_model import Register, type_limits
from protocol.registers import (
    address_table,
    by_address,
    by_name,
    check_raw,
    check_read,
    check_write,
    defaults,
    device_kind_for_address,
    find,
    registers,
    require_raw,
)
from protocol.values import force_count_to_n, quantize, to_engineering, to_raw

ALL = [reg for table in REGISTER_TABLES.values() for reg in table]
ACT = DeviceKind.ACTUATOR

# Names the firmware and the bench rely on.
REQUIRED_ACTUATOR = [
    "PROTOCOL_VERSION", "FIRMWARE_VERSION", "BOARD_ID", "CAPABILITIES", "MODE", "CONTROL_LAW",
    "PWM_OPEN_LOOP", "POSITION_SETPOINT", "FORCE_SETPOINT", "KS", "KI", "PWM_LIMIT", "PWM_DEADZONE",
    "EXC_KIND", "PRBS_SEED",
    "PRBS_BITS", "PRBS_HOLD", "PRBS_AMPLITUDE", "PRBS_OFFSET", "SQUARE_PERIOD", "SQUARE_AMPLITUDE",
    "SQUARE_OFFSET", "WATCHDOG_MS", "SOFT_MIN", "SOFT_MAX", "FORCE_LIMIT", "STATUS", "FAULTS", "CLEAR_FAULTS",
    "TICK", "LAST_TICK_LATENESS_US", "MAX_TICK_LATENESS_US",
]  # fmt: skip
REQUIRED_BRIDGE = ["FRAMES_IN", "FRAMES_OUT", "CRC_ERRORS", "FRAMING_ERRORS", "TELEMETRY_DROPPED",
                   "TELEMETRY_PERIOD", "BAUD", "TICK", "TIME_MODE", "SPEED_X100", "CREDIT_TICKS"]  # fmt: skip
REQUIRED_FIXTURE = ["TARGET_BOARD", "PAYLOAD_G", "CLAMP", "SUPPLY_KPA", "LINK_DROP_PPM", "LINK_BER_PPM",
                    "LINK_LATENCY_US"]  # fmt: skip
BANK_SUFFIXES = [
    "A1",
    "A2",
    "A3",
    "C1",
    "C2",
    "C3",
    "KC1",
    "KC2",
    "KC3",
    "PC",
    "KOB1",
    "KOB2",
    "KOB3",
    "PSI",
    "N",
]


@pytest.mark.parametrize(
    ("kind", "names"),
    [(DeviceKind.ACTUATOR, REQUIRED_ACTUATOR), (DeviceKind.BRIDGE, REQUIRED_BRIDGE),
     (DeviceKind.FIXTURE, REQUIRED_FIXTURE)],
)  # fmt: skip
def test_required_registers_exist(kind: DeviceKind, names: list[str]) -> None:
    for name in names:
        assert by_name(name, kind).name == name


def test_each_gain_bank_has_the_same_layout_and_is_idle_only() -> None:
    for prefix, base in GAIN_BANKS.items():
        bank = [by_name(f"{prefix}_{suffix}") for suffix in BANK_SUFFIXES]
        assert [reg.address - base for reg in bank] == list(range(len(BANK_SUFFIXES)))
        assert all(reg.idle_only and reg.access is Access.RW for reg in bank)
        assert [reg.type.value for reg in bank[:13]] == ["i32"] * 13


def test_table_invariants() -> None:
    for kind, table in REGISTER_TABLES.items():
        addresses = [reg.address for reg in table]
        assert addresses == sorted(addresses) and len(set(addresses)) == len(addresses), kind
        assert len({reg.name for reg in table}) == len(table)
        for reg in table:
            low, high = type_limits(reg.type)
            assert reg.device is kind
            assert low <= reg.minimum <= reg.default <= reg.maximum <= high, reg.name
            assert reg.doc and reg.unit and reg.scale > 0
            assert reg.address != k.NO_REGISTER


def test_identity_block_is_common_to_every_device_kind() -> None:
    blocks = [[(r.name, r.address, r.type) for r in registers(kind)[:6]] for kind in DeviceKind]
    assert blocks[0] == blocks[1] == blocks[2]
    for kind in DeviceKind:
        assert by_name("DEVICE_KIND", kind).default == int(kind)


def test_a_bad_row_is_refused_naming_the_register() -> None:
    with pytest.raises(ValueError, match="register BAD: default 300 outside"):
        Register("BAD", 0x10, ACT, k.RegType.U16, 1, "x", 0, 255, Access.RW, 300, "doc")
    with pytest.raises(ValueError, match=r"register BAD: range \[0, 300\]"):
        Register("BAD", 0x10, ACT, k.RegType.U8, 1, "x", 0, 300, Access.RW, 0, "doc")


def test_lookups() -> None:
    mode = by_name("MODE")
    assert find(ACT, mode.address) is mode and by_address(ACT, mode.address) is mode
    assert address_table(ACT)[mode.address] is mode and len(address_table(ACT)) == 256
    assert find(ACT, 0xEE) is None and find(ACT, 300) is None
    with pytest.raises(RegisterError, match="no actuator register at address 0xee") as info:
        by_address(ACT, 0xEE)
    assert info.value.code is ErrorCode.UNKNOWN_REGISTER
    with pytest.raises(RegisterError, match="no bridge register named 'MODE'"):
        by_name("MODE", DeviceKind.BRIDGE)
    assert defaults(ACT)[mode.address] == k.Mode.IDLE


def test_addresses_map_to_device_kinds() -> None:
    assert device_kind_for_address(k.BRIDGE_ADDRESS) is DeviceKind.BRIDGE
    assert device_kind_for_address(k.FIXTURE_ADDRESS) is DeviceKind.FIXTURE
    assert device_kind_for_address(k.DEFAULT_ACTUATOR_ADDRESS) is DeviceKind.ACTUATOR
    assert device_kind_for_address(0x08) is DeviceKind.ACTUATOR and device_kind_for_address(0x77) is ACT
    for address in (0x00, 0x02, 0x07, 0x78, 0x7F, 0x80, 0xFF):
        assert device_kind_for_address(address) is None


def test_access_and_range_checks_return_the_board_error_codes() -> None:
    mode, status, clear = by_name("MODE"), by_name("STATUS"), by_name("CLEAR_FAULTS")
    assert check_write(ACT, mode.address, 2) is None
    assert check_write(ACT, mode.address, 6) is ErrorCode.OUT_OF_RANGE
    assert check_write(ACT, mode.address, -1) is ErrorCode.OUT_OF_RANGE
    assert check_write(ACT, status.address, 0) is ErrorCode.READ_ONLY
    assert check_write(ACT, 0xEE, 0) is ErrorCode.UNKNOWN_REGISTER
    assert check_write(ACT, clear.address, 0xFF) is None
    assert check_read(ACT, clear.address) is ErrorCode.WRITE_ONLY
    assert check_read(ACT, status.address) is None
    assert check_read(DeviceKind.BRIDGE, 0x30) is ErrorCode.UNKNOWN_REGISTER  # WATCHDOG_MS is actuator-only
    assert check_raw("POSITION_SETPOINT", 20_001) is ErrorCode.OUT_OF_RANGE
    assert check_raw("POSITION_SETPOINT", 20_000) is None
    with pytest.raises(RegisterError, match=r"PWM_LIMIT raw value 256 outside \[0, 255\]"):
        require_raw("PWM_LIMIT", 256)


def test_fixed_point_conversion() -> None:
    assert to_raw("POSITION_SETPOINT", 123.45) == 12_345
    assert to_engineering("POSITION_SETPOINT", 12_345) == pytest.approx(123.45)
    assert to_raw("FORCE_SETPOINT", -50.0) == -5_000
    assert to_raw("POSITION_A1", -1.932) == -19_320_000
    assert to_raw("KS", 0.5) == 500
    assert to_raw("PAYLOAD_G", 3.0, DeviceKind.FIXTURE) == 3_000
    with pytest.raises(RegisterError, match=r"POSITION_SETPOINT = 250.0 mm is outside \[0, 200\] mm") as info:
        to_raw("POSITION_SETPOINT", 250.0)
    assert info.value.code is ErrorCode.OUT_OF_RANGE
    with pytest.raises(RegisterError) as info:
        to_raw("FORCE_SETPOINT", math.nan)
    assert info.value.code is ErrorCode.BAD_VALUE
    with pytest.raises(RegisterError, match="OUT_OF_RANGE"):
        to_engineering("MODE", 9)


def test_quantize_rounds_half_away_from_zero() -> None:
    assert [quantize(x, 1) for x in (0.5, 1.5, 2.5, -0.5, -2.5, 0.49)] == [1, 2, 3, -1, -3, 0]


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([r for r in ALL if r.writable]), st.floats(0, 1))
def test_engineering_round_trip_within_half_a_count(reg: Register, fraction: float) -> None:
    raw = round(reg.minimum + fraction * (reg.maximum - reg.minimum))
    value = to_engineering(reg, raw)
    assert to_raw(reg, value) == raw
    assert abs(value - raw * reg.scale) <= reg.scale / 2


def test_eq40_force_conversion() -> None:
    assert force_count_to_n(0) == pytest.approx(104.9074)
    assert force_count_to_n(100) == pytest.approx(104.9074 - 84.37)


def test_largest_writes_and_reads_fit_one_frame_and_a_bank_fits_two() -> None:
    bank = [by_name(f"POSITION_{suffix}") for suffix in BANK_SUFFIXES]
    writes = [(reg.address, reg.minimum) for reg in bank]
    first, second = writes[: k.MAX_WRITE_REGISTERS], writes[k.MAX_WRITE_REGISTERS :]
    for chunk in (first, second):
        assert len(encode(WriteRequest(0x10, 0xFF, chunk))) <= k.MAX_WIRE_FRAME
        assert len(encode(ReadReply(0x10, 0xFF, chunk))) <= k.MAX_WIRE_FRAME


def test_every_enum_member_has_a_doc() -> None:
    pairs = [(k.MessageType, k.MESSAGE_TYPE_DOCS), (k.ErrorCode, k.ERROR_DOCS), (k.Mode, k.MODE_DOCS),
             (k.ControlLaw, k.CONTROL_LAW_DOCS), (k.ExcitationKind, k.EXCITATION_KIND_DOCS),
             (k.TimeMode, k.TIME_MODE_DOCS), (k.StatusBit, k.STATUS_DOCS), (k.FaultBit, k.FAULT_DOCS),
             (k.Capability, k.CAPABILITY_DOCS), (k.DeviceKind, k.DEVICE_KIND_DOCS)]  # fmt: skip
    for enum, docs in pairs:
        assert set(docs) == set(enum), enum.__name__
        assert all(docs[m] for m in enum)


def test_the_frame_arithmetic_of_the_constants() -> None:
    assert k.MAX_BODY == 62 and k.MAX_PAYLOAD == 56 and k.HEADER_SIZE == 4
    assert k.MAX_READ_REGISTERS == k.MAX_WRITE_REGISTERS == 11
    assert k.MAX_SYNC_ENTRIES == 8 and k.MAX_TELEMETRY_SAMPLES == 4
