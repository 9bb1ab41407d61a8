"""The generated C register tables hold exactly the Python register map (protocol/register_map.py)."""

from __future__ import annotations

import ctypes
from fractions import Fraction

import pytest

from emulator.cfirmware.codec import RegEntry
from protocol import c_tables
from protocol.constants import REG_TYPE_BITS, DeviceKind
from protocol.register_map import REGISTER_TABLES


@pytest.mark.parametrize("kind", list(DeviceKind), ids=lambda k: k.name)
def test_every_register_row_is_in_the_c_table(clib: ctypes.CDLL, kind: DeviceKind) -> None:
    table = sorted(REGISTER_TABLES[kind], key=lambda r: r.address)
    assert clib.pn_host_reg_count(int(kind)) == len(table)
    offset = 0
    for index, reg in enumerate(table):
        entry = RegEntry()
        assert clib.pn_host_reg_entry(int(kind), index, ctypes.byref(entry))
        assert entry.address == reg.address, reg.name
        assert entry.type == c_tables.TYPE_CODES[reg.type], reg.name
        assert entry.minimum == reg.minimum & 0xFFFF_FFFF, reg.name
        assert entry.maximum == reg.maximum & 0xFFFF_FFFF, reg.name
        assert entry.default == reg.default & 0xFFFF_FFFF, reg.name
        assert bool(entry.flags & c_tables.FLAG_READABLE) == reg.readable, reg.name
        assert bool(entry.flags & c_tables.FLAG_WRITABLE) == reg.writable, reg.name
        assert bool(entry.flags & c_tables.FLAG_IDLE_ONLY) == reg.idle_only, reg.name
        assert bool(clib.pn_host_wire_signed(int(kind), reg.address)) == reg.wire_signed, reg.name
        num, den = ctypes.c_uint32(), ctypes.c_uint32()
        clib.pn_host_scale(int(kind), index, ctypes.byref(num), ctypes.byref(den))
        assert Fraction(num.value, den.value) == Fraction(reg.scale).limit_denominator(10**10), reg.name
        assert entry.offset == offset, reg.name
        offset += REG_TYPE_BITS[reg.type] // 8
    assert clib.pn_host_storage_size(int(kind)) == offset


def test_unknown_registers_travel_signed(clib: ctypes.CDLL) -> None:
    assert clib.pn_host_wire_signed(int(DeviceKind.ACTUATOR), 0xFE) == 1
    assert clib.pn_host_wire_signed(int(DeviceKind.BRIDGE), 0x05) == 0  # TICK is u32


def test_a_scale_that_is_no_exact_fraction_is_refused() -> None:
    assert c_tables.scale_fraction(1e-7) == Fraction(1, 10_000_000)
    assert c_tables.scale_fraction(0.001) == Fraction(1, 1000)
    with pytest.raises(ValueError, match="not a fraction"):
        c_tables.scale_fraction(3.141592653589793)


def test_generated_header_names_every_register_with_index_and_offset() -> None:
    header = c_tables.render_header()
    for kind, tag in c_tables.KIND_TAG.items():
        for reg in REGISTER_TABLES[kind]:
            assert f"#define PN_{tag}_{reg.name} 0x{reg.address:02X}u" in header
            assert f"#define PN_{tag}_I_{reg.name} " in header
            assert f"#define PN_{tag}_O_{reg.name} " in header
