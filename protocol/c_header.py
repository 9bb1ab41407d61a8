"""Generate ``pneumo_protocol.h`` for firmware authors from the constants and the register map.

The header holds every number of the protocol as a macro (version, frame limits, CRC parameters, addresses,
message types, error codes, modes, bits, the I2C transactions between bridge and boards, and per register:
address, limits, default and scale) plus small
``static inline`` C99 functions: bitwise CRC-16 (no table: flash is 16 KB), COBS encode/decode, a frame
encoder/decoder and big-endian value helpers. ``tests/protocol/test_protocol_c_header.py`` compiles it with
``cc -Wall -Werror -std=c99``.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag

from protocol import constants as k
from protocol import i2c
from protocol.codec import FrameErrorKind
from protocol.constants import DeviceKind
from protocol.register_map import REGISTER_TABLES
from protocol.version import PROTOCOL_VERSION

PREFIX = "PNEUMO"
KIND_PREFIX = {DeviceKind.BRIDGE: "BRG", DeviceKind.ACTUATOR: "ACT", DeviceKind.FIXTURE: "FIX"}

_FUNCTIONS = r"""
/* ---- functions ----------------------------------------------------------------------------------- */

/* CRC-16 register after len bytes from PNEUMO_CRC_INIT, bit by bit (no table), without the final XOR.
 * Over an intact body including its CRC it equals PNEUMO_CRC_RESIDUE. */
static inline uint16_t pneumo_crc16_register(const uint8_t *data, size_t len)
{
    uint16_t crc = PNEUMO_CRC_INIT;
    size_t i;
    int bit;
    for (i = 0; i < len; i++) {
        crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)data[i] << 8));
        for (bit = 0; bit < 8; bit++) {
            if (crc & 0x8000u) {
                crc = (uint16_t)((uint16_t)(crc << 1) ^ PNEUMO_CRC_POLY);
            } else {
                crc = (uint16_t)(crc << 1);
            }
        }
    }
    return crc;
}

/* CRC-16/GENIBUS: the value sent after a frame's header and payload.
 * pneumo_crc16("123456789", 9) == PNEUMO_CRC_CHECK. */
static inline uint16_t pneumo_crc16(const uint8_t *data, size_t len)
{
    return (uint16_t)(pneumo_crc16_register(data, len) ^ PNEUMO_CRC_XOROUT);
}

/* COBS-encode len bytes of src into dst (room for len + len / 254 + 1 bytes); no delimiter written.
 * Returns the encoded length. Canonical form: no empty block after a final full 254-byte block. */
static inline size_t pneumo_cobs_encode(const uint8_t *src, size_t len, uint8_t *dst)
{
    size_t read = 0;
    size_t write = 1;
    size_t code_at = 0;
    uint8_t code = 1;
    while (read < len) {
        uint8_t byte = src[read++];
        if (byte != 0u) {
            dst[write++] = byte;
            code++;
        }
        if (byte == 0u || code == 0xFFu) {
            dst[code_at] = code;
            code = 1;
            code_at = write;
            if (byte == 0u || read < len) {
                write++;
            }
        }
    }
    dst[code_at] = code;
    return write;
}

/* COBS-decode len bytes (without the delimiter) of src into dst (room for len bytes).
 * Returns the decoded length, or 0 if src is not valid COBS. */
static inline size_t pneumo_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst)
{
    size_t read = 0;
    size_t write = 0;
    while (read < len) {
        uint8_t code = src[read];
        uint8_t i;
        if (code == 0u || read + code > len) {
            return 0;
        }
        read++;
        for (i = 1; i < code; i++) {
            if (src[read] == 0u) {
                return 0;
            }
            dst[write++] = src[read++];
        }
        if (code != 0xFFu && read < len) {
            dst[write++] = 0;
        }
    }
    return write;
}

/* Store a 4-byte register value big-endian (the wire form of every register value). */
static inline void pneumo_put_u32(uint8_t *dst, uint32_t value)
{
    dst[0] = (uint8_t)(value >> 24);
    dst[1] = (uint8_t)(value >> 16);
    dst[2] = (uint8_t)(value >> 8);
    dst[3] = (uint8_t)value;
}

static inline void pneumo_put_i32(uint8_t *dst, int32_t value)
{
    pneumo_put_u32(dst, (uint32_t)value);
}

static inline uint32_t pneumo_get_u32(const uint8_t *src)
{
    return ((uint32_t)src[0] << 24) | ((uint32_t)src[1] << 16) | ((uint32_t)src[2] << 8) | (uint32_t)src[3];
}

static inline int32_t pneumo_get_i32(const uint8_t *src)
{
    uint32_t raw = pneumo_get_u32(src);
    return (raw & 0x80000000u) ? -(int32_t)(~raw) - 1 : (int32_t)raw;
}

/* Build a complete wire frame (header, payload, CRC, COBS, delimiter) into out
 * (PNEUMO_MAX_WIRE_FRAME bytes). Returns the wire length, or 0 if the payload is too long. */
static inline size_t pneumo_frame_encode(uint8_t address, uint8_t type, uint8_t seq, const uint8_t *payload,
                                         size_t payload_len, uint8_t *out)
{
    uint8_t body[PNEUMO_MAX_BODY];
    size_t n;
    size_t i;
    uint16_t crc;
    if (payload_len > PNEUMO_MAX_PAYLOAD) {
        return 0;
    }
    body[0] = address;
    body[1] = type;
    body[2] = seq;
    body[PNEUMO_LENGTH_OFFSET] = (uint8_t)payload_len;
    for (i = 0; i < payload_len; i++) {
        body[PNEUMO_HEADER_SIZE + i] = payload[i];
    }
    n = PNEUMO_HEADER_SIZE + payload_len;
    crc = pneumo_crc16(body, n);
    body[n++] = (uint8_t)(crc >> 8);
    body[n++] = (uint8_t)(crc & 0xFFu);
    n = pneumo_cobs_encode(body, n, out);
    out[n++] = PNEUMO_FRAME_DELIMITER;
    return n;
}

/* Decode one received frame (the bytes before its delimiter) into body (PNEUMO_MAX_BODY bytes).
 * Returns the body length (header + payload + CRC) if it is valid COBS, long enough, its CRC matches and
 * its length byte agrees, else 0. The payload is body[PNEUMO_HEADER_SIZE .. length - PNEUMO_CRC_SIZE). */
static inline size_t pneumo_frame_decode(const uint8_t *encoded, size_t len, uint8_t *body)
{
    size_t n;
    if (len > PNEUMO_MAX_ENCODED_FRAME) {
        return 0;
    }
    n = pneumo_cobs_decode(encoded, len, body);
    if (n < PNEUMO_MIN_BODY || pneumo_crc16_register(body, n) != PNEUMO_CRC_RESIDUE) {
        return 0;
    }
    if ((size_t)body[PNEUMO_LENGTH_OFFSET] + PNEUMO_HEADER_SIZE + PNEUMO_CRC_SIZE != n) {
        return 0;
    }
    return n;
}
"""


def _c_comment(text: str) -> str:
    return text.replace("*/", "* /")


def _define(name: str, value: str, doc: str = "") -> str:
    line = f"#define {name} {value}"
    if doc:
        line = f"{line:<56} /* {_c_comment(doc)} */"
    return line


def _hex(value: int, width: int = 2) -> str:
    return f"0x{value:0{width}X}u"


def _int(value: int) -> str:
    """A C integer literal valid for any 32-bit value (INT32_MIN needs care)."""
    if value == -(2**31):
        return "(-2147483647L - 1)"
    if value < 0:
        return f"({value}L)"
    return f"{value}uL" if value > 0x7FFF else str(value)


def _enum_block(title: str, enum: type[IntEnum] | type[IntFlag], docs: dict, prefix: str) -> list[str]:
    lines = [f"/* {title} */"]
    for member in enum:
        if member not in docs:
            raise KeyError(f"{enum.__name__}.{member.name} has no doc")
        lines.append(_define(f"{PREFIX}_{prefix}_{member.name}", _hex(int(member)), docs[member]))
    return [*lines, ""]


def _scalars() -> list[str]:
    major, minor = PROTOCOL_VERSION
    rows = [
        ("PROTOCOL_MAJOR", str(major), "protocol major version"),
        ("PROTOCOL_MINOR", str(minor), "protocol minor version"),
        ("FRAME_DELIMITER", _hex(k.FRAME_DELIMITER), "ends every frame"),
        ("MAX_WIRE_FRAME", str(k.MAX_WIRE_FRAME), "bytes on the wire incl. COBS overhead and delimiter"),
        ("MAX_ENCODED_FRAME", str(k.MAX_ENCODED_FRAME), "COBS bytes before the delimiter, at most"),
        ("MAX_BODY", str(k.MAX_BODY), "header + payload + CRC, at most"),
        ("MIN_BODY", str(k.MIN_BODY), "header + CRC"),
        ("HEADER_SIZE", str(k.HEADER_SIZE), "address, type, seq, payload length"),
        ("LENGTH_OFFSET", str(k.LENGTH_OFFSET), "offset of the payload-length byte in the body"),
        ("CRC_SIZE", str(k.CRC_SIZE), "CRC-16, big-endian, at the end of the body"),
        ("MAX_PAYLOAD", str(k.MAX_PAYLOAD), "payload bytes, at most"),
        ("WIRE_VALUE_SIZE", str(k.WIRE_VALUE_SIZE), "every register value: 4 bytes big-endian"),
        ("MAX_READ_REGISTERS", str(k.MAX_READ_REGISTERS), "registers per ReadRequest"),
        ("MAX_WRITE_REGISTERS", str(k.MAX_WRITE_REGISTERS), "registers per WriteRequest"),
        ("MAX_SYNC_ENTRIES", str(k.MAX_SYNC_ENTRIES), "entries per SyncWrite"),
        ("MAX_STREAM_BOARDS", str(k.MAX_STREAM_BOARDS), "boards per StreamConfig"),
        ("MAX_KEEPALIVE_BOARDS", str(k.MAX_KEEPALIVE_BOARDS), "boards per KeepAlive"),
        ("MAX_TELEMETRY_SAMPLES", str(k.MAX_TELEMETRY_SAMPLES), "board-samples per Telemetry frame"),
        ("BOARD_SAMPLE_SIZE", str(k.BOARD_SAMPLE_SIZE), "bytes per telemetry board-sample"),
        ("REGISTER_VALUE_SIZE", str(k.REGISTER_VALUE_SIZE), "register address + value (write, read reply)"),
        ("SYNC_HEADER_SIZE", str(k.SYNC_HEADER_SIZE), "SyncWrite's header: its device tick"),
        ("SYNC_ENTRY_SIZE", str(k.SYNC_ENTRY_SIZE), "SyncWrite entry: board, register, value"),
        ("STREAM_HEADER_SIZE", str(k.STREAM_HEADER_SIZE), "StreamConfig's header before its boards"),
        ("TELEMETRY_HEADER_SIZE", str(k.TELEMETRY_HEADER_SIZE), "Telemetry's header before its samples"),
        ("IDENTIFY_REPLY_SIZE", str(k.IDENTIFY_REPLY_SIZE), "IdentifyReply payload"),
        ("WRITE_REPLY_SIZE", str(k.WRITE_REPLY_SIZE), "WriteReply payload"),
        ("ERROR_REPLY_SIZE", str(k.ERROR_REPLY_SIZE), "ErrorReply payload"),
        ("SYNC_QUEUE_DEPTH", str(k.SYNC_QUEUE_DEPTH), "scheduled SyncWrites the bridge holds"),
        (
            "HOST_HOLD_TIMEOUT_MS",
            str(k.HOST_HOLD_TIMEOUT_MS),
            "silence after which another host may take over",
        ),
        ("CRC_POLY", _hex(k.CRC_POLY, 4), f"{k.CRC_NAME} polynomial, not reflected"),
        ("CRC_INIT", _hex(k.CRC_INIT, 4), "initial value"),
        ("CRC_XOROUT", _hex(k.CRC_XOROUT, 4), "final XOR"),
        ("CRC_CHECK", _hex(k.CRC_CHECK, 4), 'CRC of "123456789"'),
        ("CRC_RESIDUE", _hex(k.CRC_RESIDUE, 4), "CRC register over a body incl. its intact CRC"),
        ("GENERAL_CALL_ADDRESS", _hex(k.GENERAL_CALL_ADDRESS), "broadcast: SyncWrite"),
        ("BRIDGE_ADDRESS", _hex(k.BRIDGE_ADDRESS), "the bridge board"),
        ("ACTUATOR_ADDRESS_MIN", _hex(k.ACTUATOR_ADDRESS_MIN), "first actuator address"),
        ("ACTUATOR_ADDRESS_MAX", _hex(k.ACTUATOR_ADDRESS_MAX), "last actuator address"),
        ("DEFAULT_ACTUATOR_ADDRESS", _hex(k.DEFAULT_ACTUATOR_ADDRESS), "first actuator board by default"),
        ("FIXTURE_ADDRESS", _hex(k.FIXTURE_ADDRESS), "simulation-only fixture device"),
        ("NO_REGISTER", _hex(k.NO_REGISTER), "ErrorReply register field: none"),
        ("FORCE_ADC_OFFSET_N", repr(k.FORCE_ADC_OFFSET_N), "eq (40): F = offset - slope * n_p"),
        ("FORCE_ADC_SLOPE_N", repr(k.FORCE_ADC_SLOPE_N), "eq (40): N per ADC count"),
        ("TICK_PERIOD_S", repr(k.TICK_PERIOD_S), "device tick = Ts"),
    ]
    return [
        "/* ---- frame, CRC, addresses --------------------------------------------------------------- */"
    ] + [_define(f"{PREFIX}_{name}", value, doc) for name, value, doc in rows]


def _frame_error_block() -> list[str]:
    """Why a frame was dropped (protocol.codec.FrameErrorKind), numbered from 1 in its order, and the names
    a C decoder reports them by (the Python decoder's values)."""
    lines = ["/* ---- frame-error kinds (protocol.codec.FrameErrorKind; 0: a frame parsed) ---- */"]
    kinds = list(FrameErrorKind)
    for number, kind in enumerate(kinds, start=1):
        lines.append(_define(f"{PREFIX}_FE_{kind.name}", str(number), f'"{kind.value}"'))
    lines.append(_define(f"{PREFIX}_FE_KIND_COUNT", str(len(kinds) + 1), "kinds, counting 0 (no error)"))
    lines += [
        "",
        '/* "cobs_error", "too_short", ...; "ok" for 0, "?" for anything else. */',
        "static inline const char *pneumo_frame_error_name(uint8_t kind)",
        "{",
        "    switch (kind) {",
        '    case 0: return "ok";',
        *(f'    case {PREFIX}_FE_{kind.name}: return "{kind.value}";' for kind in kinds),
        '    default: return "?";',
        "    }",
        "}",
        "",
    ]
    return lines


def _i2c_block() -> list[str]:
    """The I2C transactions between bridge and boards (protocol/i2c.py)."""
    lines = ["/* ---- I2C between the bridge and the boards (protocol/i2c.py) ---- */"]
    for command in i2c.commands():
        lines.append(_define(f"{PREFIX}_I2C_{command.name}", _hex(int(command)), i2c.COMMAND_DOCS[command]))
    rows = [
        ("I2C_MAX_TRANSFER", i2c.MAX_TRANSFER, "longest write or answer: command or length byte + a body"),
        ("I2C_WRITE_RESULT_SIZE", i2c.WRITE_RESULT_SIZE, "CHECK / APPLY answer: code, register"),
        ("I2C_LATENESS_SIZE", i2c.LATENESS_SIZE, "LATENESS general call: command, last_us, max_us, overrun"),
        ("I2C_MAX_PAIRS", i2c.MAX_PAIRS, "pairs in one CHECK or APPLY"),
        ("I2C_BIT_RATE_HZ", f"{i2c.BIT_RATE_HZ}uL", "bus clock; 9 clocks per byte and its acknowledge"),
        ("I2C_POLL_US", f"{i2c.POLL_US}u", "a busy answer (length 0) is read again after this long"),
        ("I2C_ANSWER_TIMEOUT_US", f"{i2c.ANSWER_TIMEOUT_US}u", "NACK: NO_SUCH_BOARD, empty: BUS_TIMEOUT"),
    ]
    lines += [_define(f"{PREFIX}_{name}", str(value), doc) for name, value, doc in rows]
    return [*lines, ""]


def _register_block(kind: DeviceKind) -> list[str]:
    tag = KIND_PREFIX[kind]
    lines = [
        f"/* ---- {kind.name.lower()} registers ({tag}): address, [min, max] raw, default raw, scale ---- */"
    ]
    for reg in REGISTER_TABLES[kind]:
        base = f"{PREFIX}_{tag}_{reg.name}"
        access = reg.access.value + (", idle only" if reg.idle_only else "")
        lines.append(f"/* {reg.name}: {reg.type.value} {access}, unit {reg.unit}. {_c_comment(reg.doc)} */")
        lines.append(_define(base, _hex(reg.address)))
        lines.append(_define(f"{base}_MIN", _int(reg.minimum)))
        lines.append(_define(f"{base}_MAX", _int(reg.maximum)))
        lines.append(_define(f"{base}_DEFAULT", _int(reg.default)))
        lines.append(_define(f"{base}_SCALE", repr(float(reg.scale))))
    return [*lines, ""]


def render_c_header() -> str:
    """The complete header text."""
    lines = [
        "/* pneumo_protocol.h: the pneumo-hil board wire protocol for C firmware (C99).",
        " * GENERATED by `python -m protocol.export c-header` from protocol/ - do not edit by hand.",
        f" * Frame: COBS(body) 0x00, body = address, type, seq, length, payload, {k.CRC_NAME} (big-endian).",
        " * Register values travel as 4 bytes big-endian; engineering value = raw * SCALE. */",
        "#ifndef PNEUMO_PROTOCOL_H",
        "#define PNEUMO_PROTOCOL_H",
        "",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        *_scalars(),
        "",
        *_enum_block("device kinds", k.DeviceKind, k.DEVICE_KIND_DOCS, "KIND"),
        *_enum_block("message types", k.MessageType, k.MESSAGE_TYPE_DOCS, "MSG"),
        *_enum_block("error codes (ErrorReply)", k.ErrorCode, k.ERROR_DOCS, "ERR"),
        *_enum_block("MODE values", k.Mode, k.MODE_DOCS, "MODE"),
        *_enum_block("CONTROL_LAW values", k.ControlLaw, k.CONTROL_LAW_DOCS, "LAW"),
        *_enum_block("EXC_KIND values", k.ExcitationKind, k.EXCITATION_KIND_DOCS, "EXC"),
        *_enum_block("TIME_MODE values", k.TimeMode, k.TIME_MODE_DOCS, "TIME"),
        *_enum_block("NV_COMMAND values", k.NvCommand, k.NV_COMMAND_DOCS, "NV"),
        *_enum_block("NV_STATUS values", k.NvStatus, k.NV_STATUS_DOCS, "NV_STATUS"),
        *_enum_block("FIRMWARE_TARGET values", k.FirmwareTarget, k.FIRMWARE_TARGET_DOCS, "TARGET"),
        *_enum_block("STATUS bits", k.StatusBit, k.STATUS_DOCS, "STATUS"),
        *_enum_block("FAULTS bits", k.FaultBit, k.FAULT_DOCS, "FAULT"),
        *_enum_block("capability bits", k.Capability, k.CAPABILITY_DOCS, "CAP"),
        *_frame_error_block(),
        *_i2c_block(),
        *_register_block(DeviceKind.ACTUATOR),
        *_register_block(DeviceKind.BRIDGE),
        *_register_block(DeviceKind.FIXTURE),
        _FUNCTIONS.strip("\n"),
        "",
        "#endif /* PNEUMO_PROTOCOL_H */",
        "",
    ]
    return "\n".join(lines)
