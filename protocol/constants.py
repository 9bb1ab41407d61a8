"""Every number of the wire protocol in one place: version, frame limits, CRC, addresses, codes and bits.

The C header and the markdown reference are generated from these definitions (``python -m protocol.export``),
so a firmware written in C and the Python codec share one source. Each enumeration member has a one-line
doc in the ``*_DOCS`` mapping beside it; the exporters fail if one is missing.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag, StrEnum
from typing import Final

# --- version ---------------------------------------------------------------------------------------------
PROTOCOL_MAJOR: Final = 2
"""Incremented on any change a peer of the previous major cannot parse or would misinterpret."""
PROTOCOL_MINOR: Final = 1
"""Incremented on additions an older peer can ignore (new registers, new capability bits)."""

# --- link ------------------------------------------------------------------------------------------------
DEFAULT_BAUD: Final = 115_200
"""UART bit rate of the host link by default (8N1)."""
UART_BITS_PER_BYTE: Final = 10
"""8N1: one start bit, eight data bits, one stop bit per byte on the wire."""
TICK_PERIOD_S: Final = 0.01
"""Device tick = the controller's sample time Ts (s)."""

# --- framing ---------------------------------------------------------------------------------------------
FRAME_DELIMITER: Final = 0x00
"""Ends every frame on the wire; COBS guarantees it appears nowhere else."""
MAX_WIRE_FRAME: Final = 64
"""Largest frame on the wire in bytes, COBS overhead and the delimiter included."""
COBS_OVERHEAD: Final = 1
"""COBS adds one code byte per started 254-byte block; a body is always shorter than 254 bytes."""
COBS_MAX_BLOCK: Final = 254
"""Longest run of non-zero bytes one COBS code byte can cover (code 0xFF)."""
MAX_ENCODED_FRAME: Final = MAX_WIRE_FRAME - 1
"""Largest COBS-encoded frame without its delimiter: the decoder's buffer size."""
MAX_BODY: Final = MAX_WIRE_FRAME - 1 - COBS_OVERHEAD
"""Largest frame body (header + payload + CRC) before COBS encoding."""
HEADER_SIZE: Final = 4
"""Body header: address u8, message type u8, sequence u8, payload length u8."""
LENGTH_OFFSET: Final = 3
"""Offset of the payload-length byte in the body header. The CRC covers it, so a frame that lost or gained
bytes on the wire (a different decoded body length) is refused whatever its CRC."""
CRC_SIZE: Final = 2
"""CRC-16 at the end of the body, big-endian."""
MIN_BODY: Final = HEADER_SIZE + CRC_SIZE
"""Shortest valid body: header and CRC with an empty payload."""
MAX_PAYLOAD: Final = MAX_BODY - HEADER_SIZE - CRC_SIZE
"""Largest message payload in bytes."""
WIRE_VALUE_SIZE: Final = 4
"""Every register value travels as 4 bytes, big-endian (two's complement unless the register is u32)."""
SEQUENCE_MODULUS: Final = 256
"""Sequence numbers are u8 and wrap."""

# --- CRC-16/GENIBUS ---------------------------------------------------------------------------------------
CRC_NAME: Final = "CRC-16/GENIBUS"
"""The catalogue name of the frame check."""
CRC_POLY: Final = 0x1021
"""Generator polynomial x^16 + x^12 + x^5 + 1 (not reflected)."""
CRC_INIT: Final = 0xFFFF
"""CRC register initial value."""
CRC_XOROUT: Final = 0xFFFF
"""Final XOR. Without one (protocol 1, CRC-16/CCITT-FALSE) appending a zero byte to an intact body keeps
its residue, so a frame whose CRC ended in 0x00 and lost its last COBS byte still passed. It also makes
protocol 1 and 2 peers reject each other's frames at the CRC."""
CRC_CHECK: Final = 0xD64E
"""CRC of the ASCII bytes "123456789" (the catalogue's check value)."""
CRC_CHECK_INPUT: Final = b"123456789"
"""The catalogue's check input."""
CRC_RESIDUE: Final = 0x1D0F
"""CRC register (before the final XOR) after a whole intact body including its big-endian CRC."""

# --- addresses (I2C 7-bit) -------------------------------------------------------------------------------
GENERAL_CALL_ADDRESS: Final = 0x00
"""Broadcast: SyncWrite only; the bridge answers with one summary reply at this address."""
BRIDGE_ADDRESS: Final = 0x01
"""The communication (bridge) board itself: identity, link counters, stream, device time."""
ACTUATOR_ADDRESS_MIN: Final = 0x08
"""Lowest actuator board address (0x00..0x07 are reserved by I2C)."""
ACTUATOR_ADDRESS_MAX: Final = 0x77
"""Highest actuator board address (0x78..0x7F are reserved by I2C)."""
DEFAULT_ACTUATOR_ADDRESS: Final = 0x10
"""Address of the first actuator board by default."""
FIXTURE_ADDRESS: Final = 0x7E
"""The simulation-only fixture device (payload, clamp, supply, link faults); absent on real hardware."""
NO_REGISTER: Final = 0xFF
"""ErrorReply register field when no single register is at fault; no register has this address."""

# --- message payload limits (derived from MAX_PAYLOAD) ---------------------------------------------------
REGISTER_VALUE_SIZE: Final = 1 + WIRE_VALUE_SIZE
"""One (register u8, value 4 bytes) pair in ReadReply / WriteRequest."""
MAX_READ_REGISTERS: Final = MAX_PAYLOAD // REGISTER_VALUE_SIZE
"""Registers per ReadRequest: as many as the ReadReply can carry back."""
MAX_WRITE_REGISTERS: Final = MAX_PAYLOAD // REGISTER_VALUE_SIZE
"""Registers per WriteRequest."""
SYNC_HEADER_SIZE: Final = 4
"""SyncWrite payload header: at_tick u32."""
SYNC_ENTRY_SIZE: Final = 2 + WIRE_VALUE_SIZE
"""One SyncWrite entry: board u8, register u8, value 4 bytes."""
MAX_SYNC_ENTRIES: Final = (MAX_PAYLOAD - SYNC_HEADER_SIZE) // SYNC_ENTRY_SIZE
"""Entries per SyncWrite frame."""
STREAM_HEADER_SIZE: Final = 2
"""StreamConfig payload header: period_ticks u16."""
MAX_STREAM_BOARDS: Final = MAX_PAYLOAD - STREAM_HEADER_SIZE
"""Board addresses per StreamConfig."""
MAX_KEEPALIVE_BOARDS: Final = MAX_PAYLOAD
"""Board addresses per KeepAlive."""
TELEMETRY_HEADER_SIZE: Final = 4
"""Telemetry payload header: tick u32 (the stream sequence is the frame's sequence byte)."""
BOARD_SAMPLE_SIZE: Final = 12
"""Telemetry board-sample: board u8, position, force, pwm, setpoint i16, mode, status, faults u8."""
MAX_TELEMETRY_SAMPLES: Final = (MAX_PAYLOAD - TELEMETRY_HEADER_SIZE) // BOARD_SAMPLE_SIZE
"""Board-samples per telemetry frame; more boards take more frames in the same tick."""
IDENTIFY_REPLY_SIZE: Final = 12
"""IdentifyReply payload: 6 x u8, board_id u32, capabilities u16."""
WRITE_REPLY_SIZE: Final = 4
"""WriteReply payload: tick u32."""
ERROR_REPLY_SIZE: Final = 3
"""ErrorReply payload: code u8, register u8, board u8."""

# --- device-side limits ----------------------------------------------------------------------------------
SYNC_QUEUE_DEPTH: Final = 4
"""Scheduled SyncWrites the bridge holds; one more is refused with QUEUE_FULL."""
IMMEDIATE_TICK: Final = 0
"""SyncWrite at_tick value meaning 'apply at the start of the next tick'."""
HOST_HOLD_TIMEOUT_MS: Final = 2_000
"""A link that spoke holds the bridge until it has been silent this long (wall time); meanwhile frames
from any other link are answered OTHER_HOST and not served."""

# --- physical quantities in the register map and telemetry -----------------------------------------------
POSITION_COUNT_MM: Final = 0.01
"""Encoder resolution: mm per count."""
STROKE_COUNTS: Final = 20_000
"""Actuator stroke, 200 mm, in encoder counts."""
POSITION_DEADBAND_MAX_COUNTS: Final = 500
"""Largest POSITION_DEADBAND: 5 mm in encoder counts."""
FORCE_UNIT_N: Final = 0.01
"""Force register unit (setpoints, limits): N per count."""
FORCE_MAX_COUNTS: Final = 15_000
"""Force setpoints and limits are within +-150 N."""
FORCE_ADC_OFFSET_N: Final = 104.9074
"""Eq (40): Y_N = FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * n_p."""
FORCE_ADC_SLOPE_N: Final = 0.8437
"""Eq (40): newtons per ADC count (the sign is negative: more counts, less force)."""
FORCE_ADC_MIN: Final = -1024
"""11-bit signed delta-sigma ADC count n_p, lowest."""
FORCE_ADC_MAX: Final = 1023
"""11-bit signed delta-sigma ADC count n_p, highest."""
PWM_MAX: Final = 255
"""8-bit PWM magnitude; the signed duty is -255..255 (+ valve 1 extends, - valve 2 retracts)."""
MAX_GAIN_N: Final = 50
"""Largest PFC coincidence horizon n the register map accepts."""


class DeviceKind(IntEnum):
    """What sits at an address; selects the register map."""

    BRIDGE = 0
    ACTUATOR = 1
    FIXTURE = 2


DEVICE_KIND_DOCS: Final[dict[DeviceKind, str]] = {
    DeviceKind.BRIDGE: "The communication board: UART to the host, I2C master to the actuator boards.",
    DeviceKind.ACTUATOR: "One actuator board (PSoC): sensors, valves, the control loop.",
    DeviceKind.FIXTURE: "Simulation-only lab fixture: payload, clamp, supply pressure, link faults.",
}


class MessageType(IntEnum):
    """Message type byte. Requests (host to device) are below 0x80, replies and telemetry at 0x80 and up."""

    IDENTIFY_REQUEST = 0x01
    READ_REQUEST = 0x02
    WRITE_REQUEST = 0x03
    SYNC_WRITE = 0x04
    STREAM_CONFIG = 0x05
    KEEPALIVE = 0x06
    IDENTIFY_REPLY = 0x81
    READ_REPLY = 0x82
    WRITE_REPLY = 0x83
    ERROR_REPLY = 0x8E
    TELEMETRY = 0x90


MESSAGE_TYPE_DOCS: Final[dict[MessageType, str]] = {
    MessageType.IDENTIFY_REQUEST: "Ask a device for its versions, kind, id and capabilities.",
    MessageType.READ_REQUEST: "Read up to 11 registers (all or none).",
    MessageType.WRITE_REQUEST: "Write up to 11 registers atomically: all checked, then all applied, or none.",
    MessageType.SYNC_WRITE: "Broadcast writes to several boards, applied together at one device tick.",
    MessageType.STREAM_CONFIG: "Telemetry period in ticks (0 = off) and the boards streamed, in order.",
    MessageType.KEEPALIVE: "Feed the host watchdog of the listed boards (and no other); answered WriteReply.",
    MessageType.IDENTIFY_REPLY: "Versions, device kind, board id and capability bits.",
    MessageType.READ_REPLY: "(register, value) pairs in the order requested.",
    MessageType.WRITE_REPLY: (
        "Acknowledges WriteRequest, SyncWrite, StreamConfig, KeepAlive; carries the device tick."
    ),
    MessageType.ERROR_REPLY: "The request was refused: error code, offending register, board concerned.",
    MessageType.TELEMETRY: "Unsolicited from the bridge: one sample of each streamed board at one tick.",
}

REQUEST_TYPES: Final = frozenset(t for t in MessageType if t < 0x80)
"""Message types a host sends."""


class ErrorCode(IntEnum):
    """ErrorReply code. 0 is never sent."""

    UNKNOWN_REGISTER = 1
    READ_ONLY = 2
    OUT_OF_RANGE = 3
    BAD_LENGTH = 4
    WRONG_MODE = 5
    FAULT_ACTIVE = 6
    NO_SUCH_BOARD = 7
    BUS_TIMEOUT = 8
    UNKNOWN_MESSAGE = 9
    BUSY = 10
    TOO_LATE = 11
    QUEUE_FULL = 12
    BAD_VALUE = 13
    WRITE_ONLY = 14
    BAD_ADDRESS = 15
    OTHER_HOST = 16


ERROR_DOCS: Final[dict[ErrorCode, str]] = {
    ErrorCode.UNKNOWN_REGISTER: "No register at this address on this device kind.",
    ErrorCode.READ_ONLY: "The register is read-only; nothing was written.",
    ErrorCode.OUT_OF_RANGE: "The raw value is outside the register's [min, max]; nothing was written.",
    ErrorCode.BAD_LENGTH: "The payload length does not fit the message type.",
    ErrorCode.WRONG_MODE: "Not allowed in the current mode (e.g. gain banks are written only while idle).",
    ErrorCode.FAULT_ACTIVE: "A latched fault forbids entering an active mode; clear it first.",
    ErrorCode.NO_SUCH_BOARD: "No board acknowledged this I2C address (NACK).",
    ErrorCode.BUS_TIMEOUT: "The board did not answer on the I2C bus in time.",
    ErrorCode.UNKNOWN_MESSAGE: "The message type is not known to this device.",
    ErrorCode.BUSY: "The device cannot take the request now; retry later.",
    ErrorCode.TOO_LATE: "A SyncWrite was scheduled for a tick that has already run.",
    ErrorCode.QUEUE_FULL: "The bridge's SyncWrite queue is full.",
    ErrorCode.BAD_VALUE: "A field of the request is invalid (e.g. a repeated register, a non-board address).",
    ErrorCode.WRITE_ONLY: "The register is a write-only command and cannot be read.",
    ErrorCode.BAD_ADDRESS: "This message type is not accepted at this address (e.g. a read to 0x00).",
    ErrorCode.OTHER_HOST: (
        "Another host holds the bridge: this link is not served until that one has been silent for "
        "HOST_HOLD_TIMEOUT_MS."
    ),
}


class Mode(IntEnum):
    """Actuator MODE register."""

    IDLE = 0
    OPEN_LOOP = 1
    POSITION = 2
    FORCE = 3
    COMPLIANCE = 4
    EXCITATION = 5


MODE_DOCS: Final[dict[Mode, str]] = {
    Mode.IDLE: "Valves closed (PWM 0), controllers reset.",
    Mode.OPEN_LOOP: "PWM_OPEN_LOOP goes to the valves unmodified.",
    Mode.POSITION: "Position PFC-O on the POSITION gain bank; setpoint POSITION_SETPOINT.",
    Mode.FORCE: "Force PFC-O on the FORCE gain bank; setpoint FORCE_SETPOINT.",
    Mode.COMPLIANCE: "Eq (41)-(42) on POSITION_SETPOINT, KS, KI; inner force PFC-O (COMPLIANCE bank).",
    Mode.EXCITATION: "The built-in PRBS or square-wave generator drives the valves (identification).",
}


class ControlLaw(IntEnum):
    """Actuator CONTROL_LAW register."""

    PAPER = 0
    OFFSET_FREE = 1


CONTROL_LAW_DOCS: Final[dict[ControlLaw, str]] = {
    ControlLaw.PAPER: "The paper's PFC-O: u = Pc r - Kc x_hat with the eq (20) observer.",
    ControlLaw.OFFSET_FREE: (
        "Independent-model PFC with the plant-model mismatch added (docs/paper.md, Offset)."
    ),
}


class ExcitationKind(IntEnum):
    """Actuator EXC_KIND register."""

    PRBS = 0
    SQUARE = 1


EXCITATION_KIND_DOCS: Final[dict[ExcitationKind, str]] = {
    ExcitationKind.PRBS: "Maximum-length LFSR: PRBS_OFFSET +- PRBS_AMPLITUDE, PRBS_HOLD ticks per bit.",
    ExcitationKind.SQUARE: (
        "Square wave: SQUARE_OFFSET +- SQUARE_AMPLITUDE, period SQUARE_PERIOD ticks, "
        "SQUARE_HIGH_TICKS of them high (0 = half)."
    ),
}


class Mounting(IntEnum):
    """Fixture MOUNTING register: how the cylinder is mounted, i.e. how gravity acts along the rod."""

    HORIZONTAL = 0
    """Gravity across the rod: no force along it (a hung mass deflects nothing)."""
    VERTICAL_ROD_DOWN = 1
    """Hanging rod down: gravity pulls the rod out (+x), as with the paper's hanging mass of Table 3."""
    VERTICAL_ROD_UP = 2
    """Standing rod up: gravity pushes the rod in (-x)."""


class NvCommand(IntEnum):
    """Actuator NV_COMMAND register: what the board does with its non-volatile store (idle only)."""

    SAVE = 1
    RESTORE = 2
    ERASE = 3


NV_COMMAND_DOCS: Final[dict[NvCommand, str]] = {
    NvCommand.SAVE: "Write every persistent register's value into the store: every reset restores them.",
    NvCommand.RESTORE: "Load the persistent registers from the store now, as a reset does (without a valid "
    "image nothing changes).",
    NvCommand.ERASE: "Erase the store: the registers keep their values until the next reset, which then "
    "leaves the firmware's defaults, until the next SAVE.",
}


class NvStatus(IntEnum):
    """Actuator NV_STATUS register: what the store held at the last reset, RESTORE, SAVE or ERASE."""

    BLANK = 0
    LOADED = 1
    REFUSED = 2


NV_STATUS_DOCS: Final[dict[NvStatus, str]] = {
    NvStatus.BLANK: "The store is empty (never saved, or erased): the persistent registers hold their "
    "defaults.",
    NvStatus.LOADED: "The persistent registers hold the store's image (loaded at the last reset or "
    "RESTORE, or just saved).",
    NvStatus.REFUSED: "The store held an image with a bad CRC, another register layout or a value out of "
    "range: nothing of it was loaded, the persistent registers hold the defaults.",
}


class FirmwareTarget(IntEnum):
    """FIRMWARE_TARGET register (every device kind): which implementation of the firmware answers."""

    UNKNOWN = 0
    PYTHON = 1
    C_HOST = 2
    AVR = 3
    M0 = 4


FIRMWARE_TARGET_DOCS: Final[dict[FirmwareTarget, str]] = {
    FirmwareTarget.UNKNOWN: "Not stated.",
    FirmwareTarget.PYTHON: "The emulator's Python firmware (emulator/firmware, emulator/bus).",
    FirmwareTarget.C_HOST: "The C99 core (firmware/) built for the host and run in the emulator.",
    FirmwareTarget.AVR: "The C99 core built for an AVR board (firmware/targets/avr).",
    FirmwareTarget.M0: "The C99 core built for a Cortex-M0+ board (firmware/targets/m0).",
}


class TimeMode(IntEnum):
    """Bridge TIME_MODE register (how device ticks relate to wall time)."""

    REALTIME = 0
    ACCELERATED = 1
    LOCKSTEP = 2


TIME_MODE_DOCS: Final[dict[TimeMode, str]] = {
    TimeMode.REALTIME: "One tick every TICK_PERIOD_S of wall time.",
    TimeMode.ACCELERATED: "Ticks SPEED_X100 / 100 times faster than real time.",
    TimeMode.LOCKSTEP: "A tick runs only when the host has granted one through CREDIT_TICKS.",
}


class StatusBit(IntFlag):
    """Actuator STATUS register bits (live state, not latched)."""

    RUNNING = 0x01
    PWM_SATURATED = 0x02
    AT_SOFT_LIMIT = 0x04
    STALLED = 0x08
    FAULT_ACTIVE = 0x10
    WATCHDOG_ARMED = 0x20
    INTEGRATOR_CLAMPED = 0x40


STATUS_DOCS: Final[dict[StatusBit, str]] = {
    StatusBit.RUNNING: "MODE is not idle.",
    StatusBit.PWM_SATURATED: "The controller output was clamped at PWM_LIMIT this tick.",
    StatusBit.AT_SOFT_LIMIT: "The position is outside [SOFT_MIN, SOFT_MAX].",
    StatusBit.STALLED: "The rod does not move although the PWM is beyond the dead zone (clamped or blocked).",
    StatusBit.FAULT_ACTIVE: "At least one FAULTS bit is latched.",
    StatusBit.WATCHDOG_ARMED: "The host watchdog is counting (WATCHDOG_MS > 0 and MODE not idle).",
    StatusBit.INTEGRATOR_CLAMPED: "The compliance integrator is held at its limit (anti-windup).",
}


class FaultBit(IntFlag):
    """Actuator FAULTS register bits (latched until cleared through CLEAR_FAULTS)."""

    WATCHDOG = 0x01
    SOFT_LIMIT = 0x02
    FORCE_LIMIT = 0x04
    SENSOR = 0x08
    OVERRUN = 0x10


FAULT_DOCS: Final[dict[FaultBit, str]] = {
    FaultBit.WATCHDOG: "No valid host frame for WATCHDOG_MS while active: mode forced to idle.",
    FaultBit.SOFT_LIMIT: "The position left [SOFT_MIN, SOFT_MAX] while active (position mode: on either "
    "side, whatever the duty; other modes: with the duty driving it further out): mode forced to idle.",
    FaultBit.FORCE_LIMIT: "|force| exceeded FORCE_LIMIT while active: mode forced to idle.",
    FaultBit.SENSOR: "A sensor reading is implausible (ADC at its rail, encoder jump).",
    FaultBit.OVERRUN: "A tick started later than one tick period after it was due.",
}


class Capability(IntFlag):
    """IdentifyReply / CAPABILITIES register bits."""

    POSITION_PFC = 0x0001
    FORCE_PFC = 0x0002
    COMPLIANCE = 0x0004
    EXCITATION = 0x0008
    OFFSET_FREE = 0x0010
    TELEMETRY = 0x0020
    SYNC_WRITE = 0x0040
    TIME_MODES = 0x0080
    SIMULATED = 0x0100
    FIXTURE = 0x0200
    NV_STORE = 0x0400


CAPABILITY_DOCS: Final[dict[Capability, str]] = {
    Capability.POSITION_PFC: "Position PFC-O mode.",
    Capability.FORCE_PFC: "Force PFC-O mode.",
    Capability.COMPLIANCE: "Compliance (stiffness) mode, eq (41)-(42).",
    Capability.EXCITATION: "Built-in PRBS / square-wave excitation generator.",
    Capability.OFFSET_FREE: "The offset-free control law (CONTROL_LAW 1).",
    Capability.TELEMETRY: "Streams telemetry (bridge).",
    Capability.SYNC_WRITE: "Accepts scheduled SyncWrite (bridge).",
    Capability.TIME_MODES: "Accelerated and lockstep device time (bridge, emulator).",
    Capability.SIMULATED: "An emulated device, not hardware.",
    Capability.FIXTURE: "Serves the simulation fixture registers.",
    Capability.NV_STORE: "Keeps the persistent registers in a non-volatile store (NV_COMMAND).",
}


class RegType(StrEnum):
    """Declared storage type of a register on the MCU."""

    U8 = "u8"
    I8 = "i8"
    U16 = "u16"
    I16 = "i16"
    U32 = "u32"
    I32 = "i32"


REG_TYPE_BITS: Final[dict[RegType, int]] = {
    RegType.U8: 8,
    RegType.I8: 8,
    RegType.U16: 16,
    RegType.I16: 16,
    RegType.U32: 32,
    RegType.I32: 32,
}
"""Width in bits of each register type."""
SIGNED_REG_TYPES: Final = frozenset({RegType.I8, RegType.I16, RegType.I32})
"""Register types held in two's complement."""


class Access(StrEnum):
    """Who may read or write a register over the wire."""

    RO = "ro"
    RW = "rw"
    WO = "wo"


# --- fixed-point scales of the gain banks (engineering value = raw * scale) ------------------------------
GAIN_A_SCALE: Final = 1e-7
"""Model A row a1..a3 of A(z^-1) = 1 + a1 z^-1 + a2 z^-2 + a3 z^-3 (eq 6/7), |a| < 8."""
GAIN_A_LIMIT: Final = 80_000_000
"""|raw a| bound: 8 / GAIN_A_SCALE."""
GAIN_C_SCALE: Final = 1e-9
"""Model numerator b1..b3 = the C row of eq (35), |b| < 2."""
GAIN_C_LIMIT: Final = 2_000_000_000
"""|raw b| bound: 2 / GAIN_C_SCALE (fits i32)."""
GAIN_K_SCALE: Final = 1e-6
"""PFC gains Kc (row of 3) and Pc, |.| < 1000."""
GAIN_K_LIMIT: Final = 1_000_000_000
"""|raw Kc|, |raw Pc| bound: 1000 / GAIN_K_SCALE."""
GAIN_KOB_SCALE: Final = 1e-4
"""Observer gain K_ob (column of 3), |.| < 100000."""
GAIN_KOB_LIMIT: Final = 1_000_000_000
"""|raw K_ob| bound: 100000 / GAIN_KOB_SCALE."""
GAIN_PSI_SCALE: Final = 1e-4
"""PFC reference-trajectory factor psi of eq (15), 0..1."""
GAIN_PSI_MAX: Final = 10_000
"""raw psi = 1.0."""
GAIN_BANK_SIZE: Final = 16
"""Register addresses reserved per gain bank (15 used)."""
KS_SCALE: Final = 0.001
"""Compliance stiffness ks of eq (41): N/mm per count."""
KI_SCALE: Final = 0.001
"""Compliance integral gain kI of eq (42): N/(mm s) per count."""
PAYLOAD_SCALE_KG: Final = 0.001
"""Fixture payload: kg per count (grams)."""
