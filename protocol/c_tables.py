"""Generate the C register tables (``pneumo_tables.h`` and ``pneumo_tables.c``) from the register map.

The C firmware (``firmware/``) checks and stores register values from these tables, so adding a register
stays one row of ``protocol.register_map``: the tables are regenerated at every build
(``python -m protocol.export c-tables --out DIR``), never edited by hand.

Per device kind, one flash table in address order; each entry holds the register's address, storage type,
access flags (readable, writable, idle-only, signed on the wire), raw range and default (as the 32-bit
pattern of the value), the index of its scale and the offset of its value in the kind's packed value
storage (each register takes its declared width there, so the actuator's file is a few hundred bytes of
SRAM rather than 4 bytes per address). A scale is an exact fraction num/den: engineering value =
raw * num / den, which is the fixed-point form a firmware without floating point uses. Per register the
header defines ``PN_<KIND>_I_<NAME>`` (table index), ``PN_<KIND>_O_<NAME>`` (storage offset) and, when the
scale is 10^-k, ``PN_<KIND>_DEC_<NAME>`` = k; eq (40) and the tick period are given as exact integers, and
what both firmwares share beyond the wire (``protocol.firmware``: identity, safety thresholds, the integer
units of the force law, the PRBS feedback masks) as ``PN_FW_*`` and ``pn_prbs_feedback``.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Final

from protocol import firmware, nvstore
from protocol import register_map as rm
from protocol.constants import (
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    REG_TYPE_BITS,
    TICK_PERIOD_S,
    Access,
    DeviceKind,
    RegType,
)
from protocol.register_map import REGISTER_TABLES
from protocol.register_model import Register

HEADER_NAME: Final = "pneumo_tables.h"
SOURCE_NAME: Final = "pneumo_tables.c"
KIND_TAG: Final[dict[DeviceKind, str]] = {
    DeviceKind.BRIDGE: "BRG",
    DeviceKind.ACTUATOR: "ACT",
    DeviceKind.FIXTURE: "FIX",
}
TYPE_CODES: Final[dict[RegType, int]] = nvstore.TYPE_CODES
FLAG_READABLE: Final = 0x01
FLAG_WRITABLE: Final = 0x02
FLAG_IDLE_ONLY: Final = 0x04
FLAG_WIRE_SIGNED: Final = 0x08
FLAG_PERSISTENT: Final = 0x10
MAX_SCALE_DENOMINATOR: Final = 4_000_000_000
"""Scales are fractions whose denominator fits a u32."""
_GENERATED_BY: Final = "python -m protocol.export c-tables"


def scale_fraction(scale: float) -> Fraction:
    """The exact fraction a register's scale stands for (0.01 -> 1/100); refuses a scale no small
    fraction matches to double precision, since the firmware would then compute a different value."""
    fraction = Fraction(scale).limit_denominator(MAX_SCALE_DENOMINATOR)
    if fraction <= 0 or fraction.numerator > 0xFFFF_FFFF or abs(float(fraction) - scale) > abs(scale) * 1e-15:
        raise ValueError(f"scale {scale!r} is not a fraction num/den with u32 terms")
    return fraction


def _scales() -> list[Fraction]:
    seen: list[Fraction] = []
    for table in REGISTER_TABLES.values():
        for reg in table:
            fraction = scale_fraction(reg.scale)
            if fraction not in seen:
                seen.append(fraction)
    return seen


def flags(reg: Register) -> int:
    """The entry's access flags."""
    value = 0
    if reg.access is not Access.WO:
        value |= FLAG_READABLE
    if reg.access is not Access.RO:
        value |= FLAG_WRITABLE
    if reg.idle_only:
        value |= FLAG_IDLE_ONLY
    if reg.wire_signed:
        value |= FLAG_WIRE_SIGNED
    if reg.persistent:
        value |= FLAG_PERSISTENT
    return value


def storage_layout(table: tuple[Register, ...]) -> tuple[list[int], int]:
    """Offsets of each register's value in the packed storage (declared width each), and its size."""
    offsets = []
    at = 0
    for reg in table:
        offsets.append(at)
        at += REG_TYPE_BITS[reg.type] // 8
    return offsets, at


def decimal_exponent(value: float) -> int | None:
    """k if ``value`` is exactly 10^-k (k >= 0), else None."""
    fraction = Fraction(value).limit_denominator(MAX_SCALE_DENOMINATOR)
    if fraction.numerator != 1 or abs(float(fraction) - value) > value * 1e-15:
        return None
    k = len(str(fraction.denominator)) - 1
    return k if 10**k == fraction.denominator else None


def exact_decimal(value: float, decimals: int) -> int:
    """``value`` * 10^decimals as an integer; refuses a value with more decimals."""
    scaled = Fraction(str(value)) * 10**decimals
    if scaled.denominator != 1:
        raise ValueError(f"{value!r} has more than {decimals} decimals")
    return int(scaled)


def _physics() -> list[str]:
    """Eq (40) and the tick period as exact integers, for a firmware without floating point."""
    decimals = max(len(str(v).split(".")[1]) for v in (FORCE_ADC_OFFSET_N, FORCE_ADC_SLOPE_N))
    tick = decimal_exponent(TICK_PERIOD_S)
    if tick is None:
        raise ValueError(f"TICK_PERIOD_S {TICK_PERIOD_S} is not a power of ten")
    return [
        "/* eq (40): force = (OFFSET_NUM - SLOPE_NUM * n_p) / 10^FORCE_ADC_DECIMALS N */",
        f"#define PN_FORCE_ADC_DECIMALS {decimals}",
        f"#define PN_FORCE_ADC_OFFSET_NUM {exact_decimal(FORCE_ADC_OFFSET_N, decimals)}L",
        f"#define PN_FORCE_ADC_SLOPE_NUM {exact_decimal(FORCE_ADC_SLOPE_N, decimals)}L",
        "/* the tick period Ts = 10^-TICK_PERIOD_DECIMALS s */",
        f"#define PN_TICK_PERIOD_DECIMALS {tick}",
        "",
    ]


def _nv_store() -> list[str]:
    """The image of the non-volatile store (protocol/nvstore.py): its size, layout id and offsets."""
    magic = nvstore.NV_MAGIC
    return [
        "/* the non-volatile store's image (protocol/nvstore.py): magic, layout id, saves, the persistent",
        " * registers' values in table order at their widths (little-endian), CRC-16 of all before it */",
        f"#define PN_NV_MAGIC0 0x{magic[0]:02X}u",
        f"#define PN_NV_MAGIC1 0x{magic[1]:02X}u",
        f"#define PN_NV_LAYOUT_ID 0x{nvstore.NV_LAYOUT_ID:04X}u",
        f"#define PN_NV_HEADER_SIZE {nvstore.NV_HEADER_SIZE}u",
        f"#define PN_NV_VALUES_SIZE {nvstore.NV_VALUES_SIZE}u",
        f"#define PN_NV_IMAGE_SIZE {nvstore.NV_IMAGE_SIZE}u",
        f"#define PN_NV_ERASED 0x{nvstore.NV_ERASED_BYTE:02X}u /* what erased memory reads */",
        "",
    ]


def _gain_bank() -> list[str]:
    """A gain bank's layout (protocol/register_map.py): its registers' offsets from the bank's first."""
    rows = [("A", rm.BANK_A, "A1..A3"), ("C", rm.BANK_C, "C1..C3"), ("KC", rm.BANK_KC, "KC1..KC3"),
            ("PC", rm.BANK_PC, "Pc"), ("KOB", rm.BANK_KOB, "KOB1..KOB3"), ("PSI", rm.BANK_PSI, "psi"),
            ("N", rm.BANK_N, "coincidence horizon")]  # fmt: skip
    lines = ["/* a gain bank: each register's offset from the bank's first (A1), in address order */"]
    lines += [f"#define PN_BANK_{name} {offset}u /* {doc} */" for name, offset, doc in rows]
    return [*lines, f"#define PN_BANK_SIZE {rm.BANK_N + 1}u /* registers used of each bank */", ""]


def _firmware() -> list[str]:
    """What both firmwares share beyond the wire (protocol/firmware.py)."""
    major, minor, patch = firmware.FIRMWARE_VERSION
    rows = [
        ("FIRMWARE_MAJOR", str(major), "firmware version reported by IdentifyReply"),
        ("FIRMWARE_MINOR", str(minor), ""),
        ("FIRMWARE_PATCH", str(patch), ""),
        ("BOARD_ID_BASE", _u32(firmware.BOARD_ID_BASE), "an emulated device's BOARD_ID: this + its address"),
        ("BOARD_CAPABILITIES", f"0x{int(firmware.BOARD_CAPABILITIES):04X}u", "an actuator board's bits"),
        ("BRIDGE_CAPABILITIES", f"0x{int(firmware.BRIDGE_CAPABILITIES):04X}u", "the bridge's bits"),
        ("MS_PER_TICK", str(firmware.MS_PER_TICK), "WATCHDOG_MS is counted in ticks of this"),
        ("US_PER_TICK", f"{firmware.MS_PER_TICK * 1000}uL", "a tick later than this is an overrun"),
        ("ENCODER_JUMP_COUNTS", str(firmware.ENCODER_JUMP_COUNTS), "a larger change in one tick: SENSOR"),
        ("STALL_TICKS", str(firmware.STALL_TICKS), "ticks without encoder change beyond the dead zone"),
        ("FORCE_E4_OFFSET", f"{firmware.FORCE_E4_OFFSET}L", "eq (40) in 1e-4 N: offset - slope * n_p"),
        ("FORCE_E4_SLOPE", f"{firmware.FORCE_E4_SLOPE}L", ""),
        ("E4_PER_FORCE_UNIT", str(firmware.E4_PER_FORCE_UNIT), "1e-4 N per 0.01 N register count"),
        ("N7_PER_FORCE_E4", str(firmware.N7_PER_FORCE_E4), "1e-7 N per 1e-4 N"),
        ("N7_PER_FORCE_UNIT", f"{firmware.N7_PER_FORCE_UNIT}L", "1e-7 N per 0.01 N register count"),
        ("N7_PER_KS_ERROR", str(firmware.N7_PER_KS_ERROR), "ks e of eq (41): 1e-7 N per KS count x count"),
        ("N7_PER_KI_ERROR", str(firmware.N7_PER_KI_ERROR), "kI Ts e of eq (42): 1e-7 N per KI count x count"),
        ("PRBS_BITS_MIN", str(min(firmware.PRBS_TAPS)), "LFSR lengths with a feedback mask"),
        ("PRBS_BITS_MAX", str(max(firmware.PRBS_TAPS)), ""),
    ]
    lines = ["/* ---- shared with the Python firmware (protocol/firmware.py) ---- */"]
    for name, value, doc in rows:
        lines.append(f"#define PN_FW_{name} {value}" + (f" /* {doc} */" if doc else ""))
    lines += [
        "/* feedback mask of the PRBS LFSR per register length (index = PRBS_BITS; 0 below the minimum) */",
        "extern const uint16_t pn_prbs_feedback[PN_FW_PRBS_BITS_MAX + 1] PN_FLASH;",
        "",
    ]
    return lines


def _prbs_table() -> list[str]:
    lines = ["const uint16_t pn_prbs_feedback[PN_FW_PRBS_BITS_MAX + 1] PN_FLASH = {"]
    for bits in range(max(firmware.PRBS_TAPS) + 1):
        if bits in firmware.PRBS_TAPS:
            taps = ", ".join(str(t) for t in firmware.PRBS_TAPS[bits])
            lines.append(f"    0x{firmware.prbs_feedback_mask(bits):04X}u, /* {bits}: taps {taps} */")
        else:
            lines.append("    0x0000u,")
    return [*lines, "};", ""]


def _sorted(kind: DeviceKind) -> tuple[Register, ...]:
    table = tuple(sorted(REGISTER_TABLES[kind], key=lambda r: r.address))
    addresses = [r.address for r in table]
    if len(set(addresses)) != len(addresses):
        raise ValueError(f"{kind.name}: a register address is used twice")
    return table


def _u32(value: int) -> str:
    return f"0x{value & 0xFFFF_FFFF:08X}u"


def render_header() -> str:
    """The text of pneumo_tables.h."""
    scales = _scales()
    lines = [
        "/* pneumo_tables.h: the register map of protocol/register_map.py as C tables.",
        f" * GENERATED by `{_GENERATED_BY}` - do not edit by hand. */",
        "#ifndef PNEUMO_TABLES_H",
        "#define PNEUMO_TABLES_H",
        "",
        '#include "pn_port.h"',
        "",
        "/* storage types (protocol.constants.RegType) */",
    ]
    for reg_type, code in TYPE_CODES.items():
        lines.append(f"#define PN_TYPE_{reg_type.name} {code}u")
    lines += [
        "",
        "/* entry flags */",
        f"#define PN_REG_READABLE 0x{FLAG_READABLE:02X}u",
        f"#define PN_REG_WRITABLE 0x{FLAG_WRITABLE:02X}u",
        f"#define PN_REG_IDLE_ONLY 0x{FLAG_IDLE_ONLY:02X}u /* written only while MODE is idle */",
        f"#define PN_REG_WIRE_SIGNED 0x{FLAG_WIRE_SIGNED:02X}u /* two's complement on the wire (not u32) */",
        f"#define PN_REG_PERSISTENT 0x{FLAG_PERSISTENT:02X}u /* kept in the non-volatile store */",
        "",
        *_nv_store(),
        *_gain_bank(),
        "/* One register. minimum, maximum and def are the 32-bit patterns of the raw values (read them",
        " * as int32_t unless the type is PN_TYPE_U32); engineering value = raw * num / den of",
        " * pn_scales[scale]. */",
        "typedef struct {",
        "    uint32_t minimum;",
        "    uint32_t maximum;",
        "    uint32_t def;",
        "    uint16_t offset;",
        "    uint8_t address;",
        "    uint8_t type;",
        "    uint8_t flags;",
        "    uint8_t scale;",
        "} pn_reg_t;",
        "",
        "typedef struct {",
        "    uint32_t num;",
        "    uint32_t den;",
        "} pn_scale_t;",
        "",
        *_physics(),
        *_firmware(),
        f"#define PN_SCALE_COUNT {len(scales)}u",
        "extern const pn_scale_t pn_scales[PN_SCALE_COUNT] PN_FLASH;",
        "",
    ]
    for kind, tag in KIND_TAG.items():
        table = _sorted(kind)
        offsets, size = storage_layout(table)
        lines.append(f"/* ---- {kind.name.lower()} ---- */")
        lines.append(f"#define PN_{tag}_REG_COUNT {len(table)}u")
        lines.append(f"#define PN_{tag}_STORAGE_SIZE {size}u")
        lines.append(f"extern const pn_reg_t pn_{tag.lower()}_regs[PN_{tag}_REG_COUNT] PN_FLASH;")
        for index, (reg, offset) in enumerate(zip(table, offsets, strict=True)):
            lines.append(f"#define PN_{tag}_{reg.name} 0x{reg.address:02X}u")
            lines.append(f"#define PN_{tag}_I_{reg.name} {index}u")
            lines.append(f"#define PN_{tag}_O_{reg.name} {offset}u")
            decimals = decimal_exponent(reg.scale)
            if decimals is not None:
                lines.append(f"#define PN_{tag}_DEC_{reg.name} {decimals}")
        lines.append("")
    lines += ["#endif /* PNEUMO_TABLES_H */", ""]
    return "\n".join(lines)


def render_source() -> str:
    """The text of pneumo_tables.c."""
    scales = _scales()
    lines = [
        f"/* pneumo_tables.c: GENERATED by `{_GENERATED_BY}` from protocol/register_map.py. */",
        f'#include "{HEADER_NAME}"',
        "",
        "const pn_scale_t pn_scales[PN_SCALE_COUNT] PN_FLASH = {",
    ]
    lines += [f"    {{{f.numerator}u, {f.denominator}u}}," for f in scales]
    lines += ["};", "", *_prbs_table()]
    for kind, tag in KIND_TAG.items():
        table = _sorted(kind)
        offsets, _ = storage_layout(table)
        lines.append(f"const pn_reg_t pn_{tag.lower()}_regs[PN_{tag}_REG_COUNT] PN_FLASH = {{")
        for reg, offset in zip(table, offsets, strict=True):
            scale = scales.index(scale_fraction(reg.scale))
            lines.append(
                f"    {{{_u32(reg.minimum)}, {_u32(reg.maximum)}, {_u32(reg.default)}, {offset}u, "
                f"0x{reg.address:02X}u, PN_TYPE_{reg.type.name}, 0x{flags(reg):02X}u, {scale}u}}, "
                f"/* {reg.name} */"
            )
        lines += ["};", ""]
    return "\n".join(lines)


def write_tables(directory: Path) -> list[Path]:
    """Write pneumo_tables.h and pneumo_tables.c into ``directory``; returns their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in ((HEADER_NAME, render_header()), (SOURCE_NAME, render_source())):
        path = directory / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written
