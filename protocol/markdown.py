"""Generate the reference sections of docs/protocol.md from the constants, the register map and the vectors.

Each generated section sits between ``<!-- BEGIN GENERATED: name -->`` and ``<!-- END GENERATED: name -->``
markers; ``update_document`` rewrites their content, ``stale_sections`` lists the ones that differ from the
generator (the docs test fails on any). Regenerate with
``python -m protocol.export markdown --update docs/protocol.md``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from enum import IntEnum, IntFlag

from protocol import constants as k
from protocol import nvstore as nv
from protocol.codec import encode_body
from protocol.constants import GAIN_BANK_SIZE, DeviceKind
from protocol.register_map import GAIN_BANKS, REGISTER_TABLES
from protocol.register_model import Register
from protocol.vectors import VECTORS

REGENERATE_COMMAND = "python -m protocol.export markdown --update docs/protocol.md"
BEGIN = "<!-- BEGIN GENERATED: {name} -->"
END = "<!-- END GENERATED: {name} -->"
_NOTICE = f"<!-- generated from protocol/ by `{REGENERATE_COMMAND}`; do not edit by hand -->"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return lines


def _enum_table(title: str, enum: type[IntEnum] | type[IntFlag], docs: dict, width: int = 2) -> list[str]:
    rows = [[f"`0x{int(m):0{width}X}`", f"`{m.name}`", docs[m]] for m in enum]
    return [f"**{title}**", "", *_table(["value", "name", "meaning"], rows), ""]


def _numbers() -> list[str]:
    rows = [
        ("protocol version", f"{k.PROTOCOL_MAJOR}.{k.PROTOCOL_MINOR}"),
        ("max frame on the wire (COBS + delimiter)", f"{k.MAX_WIRE_FRAME} bytes"),
        ("max body (header + payload + CRC)", f"{k.MAX_BODY} bytes"),
        ("max payload", f"{k.MAX_PAYLOAD} bytes"),
        ("registers per ReadRequest / WriteRequest", f"{k.MAX_READ_REGISTERS} / {k.MAX_WRITE_REGISTERS}"),
        ("entries per SyncWrite", str(k.MAX_SYNC_ENTRIES)),
        ("boards per StreamConfig / KeepAlive", f"{k.MAX_STREAM_BOARDS} / {k.MAX_KEEPALIVE_BOARDS}"),
        ("board-samples per Telemetry frame", str(k.MAX_TELEMETRY_SAMPLES)),
        ("bytes per board-sample (payload)", str(k.BOARD_SAMPLE_SIZE)),
        ("SyncWrite queue depth", str(k.SYNC_QUEUE_DEPTH)),
        ("host hold timeout (another link refused OTHER_HOST)", f"{k.HOST_HOLD_TIMEOUT_MS} ms"),
        ("CRC", f"{k.CRC_NAME} poly 0x{k.CRC_POLY:04X} init 0x{k.CRC_INIT:04X} "
                f"xorout 0x{k.CRC_XOROUT:04X}, residue 0x{k.CRC_RESIDUE:04X}"),
        ("CRC check value (`123456789`)", f"0x{k.CRC_CHECK:04X}"),
        ("general call / bridge / fixture", f"0x{k.GENERAL_CALL_ADDRESS:02X} / 0x{k.BRIDGE_ADDRESS:02X} / "
                                            f"0x{k.FIXTURE_ADDRESS:02X}"),
        ("actuator addresses (default first)", f"0x{k.ACTUATOR_ADDRESS_MIN:02X}.."
                                               f"0x{k.ACTUATOR_ADDRESS_MAX:02X} "
                                               f"(0x{k.DEFAULT_ACTUATOR_ADDRESS:02X})"),
    ]  # fmt: skip
    return [*_table(["quantity", "value"], [[a, b] for a, b in rows]), ""]


def render_codes() -> str:
    """Numbers, message types, error codes, enumerations and bit fields."""
    lines = [
        *_numbers(),
        *_enum_table("Message types", k.MessageType, k.MESSAGE_TYPE_DOCS),
        *_enum_table("Error codes (ErrorReply.code)", k.ErrorCode, k.ERROR_DOCS),
        *_enum_table("MODE", k.Mode, k.MODE_DOCS),
        *_enum_table("CONTROL_LAW", k.ControlLaw, k.CONTROL_LAW_DOCS),
        *_enum_table("EXC_KIND", k.ExcitationKind, k.EXCITATION_KIND_DOCS),
        *_enum_table("TIME_MODE (bridge)", k.TimeMode, k.TIME_MODE_DOCS),
        *_enum_table("NV_COMMAND", k.NvCommand, k.NV_COMMAND_DOCS),
        *_enum_table("NV_STATUS", k.NvStatus, k.NV_STATUS_DOCS),
        *_enum_table("FIRMWARE_TARGET (every device kind)", k.FirmwareTarget, k.FIRMWARE_TARGET_DOCS),
        *_enum_table("STATUS bits", k.StatusBit, k.STATUS_DOCS),
        *_enum_table("FAULTS bits (latched)", k.FaultBit, k.FAULT_DOCS),
        *_enum_table("Capability bits", k.Capability, k.CAPABILITY_DOCS, 4),
        *_enum_table("Device kinds", k.DeviceKind, k.DEVICE_KIND_DOCS),
    ]
    return "\n".join(lines).rstrip("\n")


def render_vectors() -> str:
    """One hex test vector per message type: the message, its body before COBS, and the wire bytes."""
    lines: list[str] = []
    for vector in VECTORS:
        lines += [
            f"**{vector.name}**" + (f": {vector.note}" if vector.note else ""),
            "",
            "```",
            repr(vector.message),
            f"body: {encode_body(vector.message).hex(' ')}",
            f"wire: {vector.wire.hex(' ')}",
            "```",
            "",
        ]
    return "\n".join(lines).rstrip("\n")


def _number(value: float) -> str:
    return f"{value:.10g}"


def _register_row(reg: Register) -> list[str]:
    access = reg.access.value + (" (idle)" if reg.idle_only else "") + (" nv" if reg.persistent else "")
    if reg.scale == 1:
        eng = f"{reg.minimum}..{reg.maximum}"
    else:
        eng = f"{_number(reg.minimum * reg.scale)}..{_number(reg.maximum * reg.scale)}"
    default = str(reg.default) if reg.scale == 1 else f"{reg.default} ({_number(reg.default * reg.scale)})"
    return [
        f"`0x{reg.address:02X}`",
        f"`{reg.name}`",
        reg.type.value,
        access,
        _number(reg.scale),
        reg.unit,
        f"{reg.minimum}..{reg.maximum}",
        eng,
        default,
        reg.doc,
    ]


def render_registers() -> str:
    """One table per device kind."""
    header = ["addr", "name", "type", "access", "scale", "unit", "raw range", "range", "default", "doc"]
    lines: list[str] = []
    for kind in (DeviceKind.ACTUATOR, DeviceKind.BRIDGE, DeviceKind.FIXTURE):
        lines += [f"#### {kind.name.capitalize()} registers", ""]
        lines += _table(header, [_register_row(reg) for reg in REGISTER_TABLES[kind]])
        lines.append("")
    return "\n".join(lines).rstrip("\n")


def render_nvstore() -> str:
    """The non-volatile store: its image's layout and size, and the registers it keeps."""
    values_at = nv.NV_HEADER_SIZE + nv.NV_VALUES_SIZE
    rows = [
        ["0", "2", f"magic `{nv.NV_MAGIC.decode()}`"],
        ["2", "2", f"layout id 0x{nv.NV_LAYOUT_ID:04X} (u16 LE): CRC-16 of each register's (address, type)"],
        ["4", "4", "saves (u32 LE): SAVEs taken so far, `NV_SAVES`"],
        [str(nv.NV_HEADER_SIZE), str(nv.NV_VALUES_SIZE), "each kept register's raw value, address order, LE"],
        [str(values_at), str(nv.NV_CRC_SIZE), "CRC-16 (the frame CRC) of every byte before it, LE"],
    ]
    banks = [range(base, base + GAIN_BANK_SIZE) for base in GAIN_BANKS.values()]
    names = ", ".join(
        f"`{r.name}`" for r in nv.PERSISTENT_REGISTERS if not any(r.address in bank for bank in banks)
    )
    lines = [
        f"Image: {nv.NV_IMAGE_SIZE} bytes ({len(nv.PERSISTENT_REGISTERS)} registers kept).",
        "",
        *_table(["offset", "bytes", "field"], rows),
        "",
        f"Kept (`nv` in the access column): {names} and the three gain banks (`POSITION_*`, `FORCE_*`, "
        "`COMPLIANCE_*`, A1 to N).",
    ]
    return "\n".join(lines)


SECTIONS: dict[str, Callable[[], str]] = {
    "codes": render_codes,
    "vectors": render_vectors,
    "registers": render_registers,
    "nvstore": render_nvstore,
}
"""Generated section name -> renderer."""


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(
        re.escape(BEGIN.format(name=name)) + r"\n(.*?)" + re.escape(END.format(name=name)), re.S
    )


def section_text(name: str) -> str:
    """What belongs between the markers of section ``name``."""
    return f"{_NOTICE}\n{SECTIONS[name]()}\n"


def update_document(text: str) -> str:
    """``text`` with every generated section rewritten; raises ValueError if a marker pair is missing."""
    for name in SECTIONS:
        pattern = _pattern(name)
        if not pattern.search(text):
            raise ValueError(
                f"markers for generated section {name!r} not found: add {BEGIN.format(name=name)!r}"
            )
        body = section_text(name)
        text = pattern.sub(
            lambda _m, n=name, b=body: f"{BEGIN.format(name=n)}\n{b}{END.format(name=n)}", text
        )
    return text


def stale_sections(text: str) -> list[str]:
    """Names of generated sections whose content differs from the generator (or whose markers are missing)."""
    stale = []
    for name in SECTIONS:
        match = _pattern(name).search(text)
        if match is None or match.group(1) != section_text(name):
            stale.append(name)
    return stale


def render_document_sections() -> str:
    """All sections with their markers, for ``python -m protocol.export markdown`` without --update."""
    return (
        "\n\n".join(f"{BEGIN.format(name=n)}\n{section_text(n)}{END.format(name=n)}" for n in SECTIONS) + "\n"
    )
