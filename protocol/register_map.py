"""The register map: THE one declarative table. Firmware, bench, docs and the C header derive from it.

Every value is a fixed-point integer as the 8-bit MCU holds it; engineering value = raw * scale.
Ranges are raw and inclusive. Addresses 0x00..0x05 hold the identity block, the same on every device kind, and
0xF0..0xF1 which firmware build answers.

Gain bank defaults are the paper's models (eq 6 position, eq 7 force and compliance) and the PFC-O gains
designed from them with the paper's parameters (docs/paper.md: companion form of eq 35,
K_ob = place(A^T, C^T, poles)^T, Kc = (C A^n - psi^n C) / S, Pc = (1 - psi^n) / S,
S = C (I + ... + A^(n-1)) B), quantised to the bank's scales.
``tests/protocol/test_protocol_gain_defaults.py`` recomputes them with numpy + python-control and fails
if this table drifts.
"""

from __future__ import annotations

from typing import Final

from protocol.constants import (
    ACTUATOR_ADDRESS_MAX,
    ACTUATOR_ADDRESS_MIN,
    DEFAULT_ACTUATOR_ADDRESS,
    DEFAULT_BAUD,
    FORCE_ADC_MAX,
    FORCE_ADC_MIN,
    FORCE_MAX_COUNTS,
    FORCE_UNIT_N,
    GAIN_A_LIMIT,
    GAIN_A_SCALE,
    GAIN_BANK_SIZE,
    GAIN_C_LIMIT,
    GAIN_C_SCALE,
    GAIN_K_LIMIT,
    GAIN_K_SCALE,
    GAIN_KOB_LIMIT,
    GAIN_KOB_SCALE,
    GAIN_PSI_MAX,
    GAIN_PSI_SCALE,
    KI_SCALE,
    KS_SCALE,
    MAX_GAIN_N,
    MAX_TELEMETRY_SAMPLES,
    PAYLOAD_SCALE_KG,
    POSITION_COUNT_MM,
    POSITION_DEADBAND_MAX_COUNTS,
    PWM_MAX,
    STROKE_COUNTS,
    Access,
    ControlLaw,
    DeviceKind,
    ExcitationKind,
    FirmwareTarget,
    Mode,
    Mounting,
    NvCommand,
    NvStatus,
    RegType,
    TimeMode,
)
from protocol.register_model import Register

U8, I8, U16, I16, U32, I32 = RegType.U8, RegType.I8, RegType.U16, RegType.I16, RegType.U32, RegType.I32
RO, RW, WO = Access.RO, Access.RW, Access.WO
U32_MAX: Final = 0xFFFF_FFFF
U16_MAX: Final = 0xFFFF
PPM_MAX: Final = 1_000_000

# Start address of each gain bank on the actuator board.
POSITION_BANK: Final = 0x40
FORCE_BANK: Final = 0x50
COMPLIANCE_BANK: Final = 0x60
GAIN_BANKS: Final[dict[str, int]] = {
    "POSITION": POSITION_BANK,
    "FORCE": FORCE_BANK,
    "COMPLIANCE": COMPLIANCE_BANK,
}
"""Bank prefix -> first address. Each bank: A1..A3, C1..C3, KC1..KC3, PC, KOB1..KOB3, PSI, N."""

# Offsets inside a gain bank.
BANK_A: Final = 0
BANK_C: Final = 3
BANK_KC: Final = 6
BANK_PC: Final = 9
BANK_KOB: Final = 10
BANK_PSI: Final = 13
BANK_N: Final = 14


def _identity(device: DeviceKind) -> list[Register]:
    """The identity block, at the same addresses on every device kind (read-only)."""
    return [
        Register("PROTOCOL_VERSION", 0x00, device, U16, 1, "major<<8|minor", 0, U16_MAX, RO, 0,
                 "Protocol version the device implements: major in the high byte."),
        Register("FIRMWARE_VERSION", 0x01, device, U32, 1, "maj<<16|min<<8|patch", 0, 0xFF_FFFF, RO, 0,
                 "Firmware version: major, minor, patch bytes."),
        Register("BOARD_ID", 0x02, device, U32, 1, "id", 0, U32_MAX, RO, 0, "Unique board identifier."),
        Register("CAPABILITIES", 0x03, device, U16, 1, "bits", 0, U16_MAX, RO, 0, "Capability bits."),
        Register("DEVICE_KIND", 0x04, device, U8, 1, "enum", 0, 2, RO, int(device),
                 "0 bridge, 1 actuator, 2 fixture."),
        Register("TICK", 0x05, device, U32, 1, "ticks", 0, U32_MAX, RO, 0,
                 "Device ticks run so far (one per Ts = 0.01 s of device time); wraps at 2^32."),
    ]  # fmt: skip


def _build(device: DeviceKind) -> list[Register]:
    """Which firmware build answers, at the top of the address space on every device kind (read-only)."""
    return [
        Register("FIRMWARE_TARGET", 0xF0, device, U8, 1, "enum", 0, int(max(FirmwareTarget)), RO, 0,
                 "Which implementation of the firmware answers (see FIRMWARE_TARGET)."),
        Register("FIRMWARE_BUILD", 0xF1, device, U32, 1, "hash", 0, U32_MAX, RO, 0,
                 "Build hash of the running firmware: the first 32 bits of the SHA-256 of its sources "
                 "(and, for a compiled image, compiler and flags); 0 = not stated."),
    ]  # fmt: skip


GAIN_BANK_ROWS: Final[tuple[tuple[str, int, int, RegType, float, str, int, int, str], ...]] = (
    # (key, offset, count, type, scale, unit, raw min, raw max, doc; {i} = 1-based index in the row)
    ("A", BANK_A, 3, I32, GAIN_A_SCALE, "1", -GAIN_A_LIMIT, GAIN_A_LIMIT,
     "model: a{i} of A(z^-1) = 1 + a1 z^-1 + a2 z^-2 + a3 z^-3."),
    ("C", BANK_C, 3, I32, GAIN_C_SCALE, "1/PWM", -GAIN_C_LIMIT, GAIN_C_LIMIT,
     "model: b{i} of B(z^-1), the C row of eq (35)."),
    ("KC", BANK_KC, 3, I32, GAIN_K_SCALE, "PWM", -GAIN_K_LIMIT, GAIN_K_LIMIT,
     "PFC gain Kc[{i}] = (C A^n - psi^n C)/S."),
    ("PC", BANK_PC, 1, I32, GAIN_K_SCALE, "PWM", -GAIN_K_LIMIT, GAIN_K_LIMIT, "PFC gain Pc = (1 - psi^n)/S."),
    ("KOB", BANK_KOB, 3, I32, GAIN_KOB_SCALE, "1", -GAIN_KOB_LIMIT, GAIN_KOB_LIMIT,
     "observer gain K_ob[{i}] of eq (20)."),
    ("PSI", BANK_PSI, 1, U16, GAIN_PSI_SCALE, "1", 0, GAIN_PSI_MAX, "design psi of eq (15) (informational)."),
    ("N", BANK_N, 1, U8, 1, "ticks", 1, MAX_GAIN_N, "design coincidence horizon n (informational)."),
)  # fmt: skip
"""The layout of one PFC-O gain bank, the same in every bank: a row of ``count`` registers named
``KEY1..KEYcount`` (``KEY`` alone when one) from ``offset``; each bank's defaults are keyed alike."""


def _gain_bank(prefix: str, base: int, model: str, defaults: dict[str, tuple[int, ...]]) -> list[Register]:
    """One PFC-O gain bank laid out by :data:`GAIN_BANK_ROWS` from ``base`` (all idle-only writes, all
    persistent), its docs prefixed with the ``model`` it holds."""
    rows = [
        Register(f"{prefix}_{key}{i + 1 if count > 1 else ''}", base + offset + i, DeviceKind.ACTUATOR, rtype,
                 scale, unit, low, high, RW, defaults[key][i], f"{model} {doc.format(i=i + 1)}", True,
                 persistent=True)
        for key, offset, count, rtype, scale, unit, low, high, doc in GAIN_BANK_ROWS
        for i in range(count)
    ]  # fmt: skip
    if len(rows) > GAIN_BANK_SIZE:
        raise ValueError(f"gain bank {prefix} needs {len(rows)} addresses, {GAIN_BANK_SIZE} reserved")
    return rows


# Eq (6) and eq (7) at the bank scales; gains designed as in the module docstring.
POSITION_DEFAULTS: Final[dict[str, tuple[int, ...]]] = {
    "A": (-19_320_000, 10_900_000, -1_577_000),  # -1.932, 1.09, -0.1577
    "C": (1_269_000, 451_700, -349_800),  # 0.001269, 0.0004517, -0.0003498
    "KC": (654_562, -808_227, 185_399),
    "PC": (23_367_801,),
    "KOB": (11_121_188, 3_486_988, -7_781_989),  # poles 0.05, 0.04, 0.001
    "PSI": (9_500,),
    "N": (2,),
}
FORCE_DEFAULTS: Final[dict[str, tuple[int, ...]]] = {
    "A": (-6_513_000, -2_287_000, -570_800),  # -0.6513, -0.2287, -0.05708
    "C": (40_970_000, 45_770_000, 13_790_000),  # 0.04097, 0.04577, 0.01379
    "KC": (314_502, -174_840, -66_443),
    "PC": (1_354_214,),
    "KOB": (56_200, 31_758, -10_375),  # poles 0.05, 0.23, 0.01
    "PSI": (9_200,),
    "N": (2,),
}
COMPLIANCE_DEFAULTS: Final[dict[str, tuple[int, ...]]] = {
    **FORCE_DEFAULTS,
    "KOB": (57_637, 33_862, 127),  # poles 0.05, 0.2, 0.01
}

_A = DeviceKind.ACTUATOR
_MM = POSITION_COUNT_MM
_N = FORCE_UNIT_N
_F = FORCE_MAX_COUNTS

ACTUATOR_REGISTERS: Final[tuple[Register, ...]] = (
    *_identity(_A),
    Register("LAST_TICK_LATENESS_US", 0x06, _A, U32, 1, "us", 0, U32_MAX, RO, 0,
             "How late the last tick started against its due time (emulator: wall clock)."),
    Register("MAX_TICK_LATENESS_US", 0x07, _A, U32, 1, "us", 0, U32_MAX, RO, 0,
             "Largest tick lateness since start."),
    # mode and setpoints
    Register("MODE", 0x10, _A, U8, 1, "enum", 0, int(max(Mode)), RW, int(Mode.IDLE),
             "0 idle, 1 open-loop PWM, 2 position PFC-O, 3 force PFC-O, 4 compliance, 5 excitation."),
    Register("CONTROL_LAW", 0x11, _A, U8, 1, "enum", 0, int(max(ControlLaw)), RW, int(ControlLaw.OFFSET_FREE),
             "0 the paper's PFC-O, 1 offset-free (independent model).", True, persistent=True),
    Register("PWM_OPEN_LOOP", 0x12, _A, I16, 1, "PWM", -PWM_MAX, PWM_MAX, RW, 0,
             "PWM duty in open-loop mode (+ extends)."),
    Register("POSITION_SETPOINT", 0x13, _A, I16, _MM, "mm", 0, STROKE_COUNTS, RW, STROKE_COUNTS // 2,
             "Position setpoint (position mode) and compliance target position (eq 41)."),
    Register("FORCE_SETPOINT", 0x14, _A, I16, _N, "N", -_F, _F, RW, 0, "Force setpoint (force mode)."),
    Register("KS", 0x15, _A, U16, KS_SCALE, "N/mm", 0, 20_000, RW, 1_000,
             "Compliance stiffness ks of eq (41).", persistent=True),
    Register("KI", 0x16, _A, U16, KI_SCALE, "N/(mm s)", 0, 10_000, RW, 100,
             "Compliance integral gain kI of eq (42).", persistent=True),
    Register("COMPLIANCE_I_LIMIT", 0x17, _A, U16, _N, "N", 0, _F, RW, 12_000,
             "Anti-windup bound on the compliance integrator |I| of eq (42).", persistent=True),
    Register("PWM_LIMIT", 0x18, _A, U8, 1, "PWM", 0, PWM_MAX, RW, PWM_MAX,
             "Clamp on |PWM| of every closed-loop output.", persistent=True),
    Register("PWM_DEADZONE", 0x19, _A, U8, 1, "PWM", 0, PWM_MAX - 1, RW, 0,
             "Valve opening threshold dz, the smallest duty that opens a valve (pneumo-bench calibrate "
             "measures it): closed-loop commands |u| > 0 -> dz + |u| (255 - dz)/255 (0 = off).",
             persistent=True),
    Register("POSITION_DEADBAND", 0x1A, _A, U16, _MM, "mm", 0, POSITION_DEADBAND_MAX_COUNTS, RW, 0,
             "Position mode: valves at rest while |setpoint - position| <= band (0 = off).", persistent=True),
    Register("POSITION_KNEE_COMMAND", 0x1B, _A, U8, 1, "PWM", 0, PWM_MAX - 1, RW, 0,
             "Position mode valve characteristic: knee command u_k (0 = off, plain dead-zone map).",
             persistent=True),
    Register("POSITION_KNEE_PWM", 0x1C, _A, U8, 1, "PWM", 0, PWM_MAX - 1, RW, 0,
             "Position mode valve characteristic: duty p_k at the knee (dz < p_k < 255 when u_k > 0).",
             persistent=True),
    Register("FORCE_PWM_DITHER", 0x1D, _A, U8, 1, "bool", 0, 1, RW, 0,
             "Force loop PWM dither: the command's rounding residual is added at the next tick (0 = off).",
             persistent=True),
    # excitation generator
    Register("EXC_KIND", 0x20, _A, U8, 1, "enum", 0, int(max(ExcitationKind)), RW, int(ExcitationKind.PRBS),
             "Excitation waveform: 0 PRBS, 1 square."),
    Register("PRBS_SEED", 0x21, _A, U16, 1, "bits", 1, U16_MAX, RW, 0xACE1,
             "Initial LFSR state (nonzero; masked to PRBS_BITS)."),
    Register("PRBS_BITS", 0x22, _A, U8, 1, "bits", 2, 16, RW, 10,
             "LFSR register length (period 2^bits - 1)."),
    Register("PRBS_HOLD", 0x23, _A, U16, 1, "ticks", 1, U16_MAX, RW, 5, "Ticks each PRBS bit is held."),
    Register("PRBS_AMPLITUDE", 0x24, _A, U8, 1, "PWM", 0, PWM_MAX, RW, 100,
             "PRBS amplitude around the offset."),
    Register("PRBS_OFFSET", 0x25, _A, I16, 1, "PWM", -PWM_MAX, PWM_MAX, RW, 0, "PRBS bias."),
    Register("SQUARE_PERIOD", 0x26, _A, U16, 1, "ticks", 2, U16_MAX, RW, 400, "Square-wave period."),
    Register("SQUARE_AMPLITUDE", 0x27, _A, U8, 1, "PWM", 0, PWM_MAX, RW, 100, "Square-wave amplitude."),
    Register("SQUARE_OFFSET", 0x28, _A, I16, 1, "PWM", -PWM_MAX, PWM_MAX, RW, 0, "Square-wave bias."),
    Register("SQUARE_HIGH_TICKS", 0x29, _A, U16, 1, "ticks", 0, U16_MAX, RW, 0,
             "Ticks at offset + amplitude per period, < SQUARE_PERIOD (0 = the longer half, symmetric)."),
    # safety
    Register("WATCHDOG_MS", 0x30, _A, U16, 1, "ms", 0, 60_000, RW, 500,
             "Host watchdog timeout while active (0 = off); counted in device ticks.", persistent=True),
    Register("SOFT_MIN", 0x31, _A, I16, _MM, "mm", 0, STROKE_COUNTS, RW, 200, "Soft stroke limit, low end.",
             persistent=True),
    Register("SOFT_MAX", 0x32, _A, I16, _MM, "mm", 0, STROKE_COUNTS, RW, STROKE_COUNTS - 200,
             "Soft stroke limit, high end.", persistent=True),
    Register("FORCE_LIMIT", 0x33, _A, U16, _N, "N", 0, _F, RW, 14_000, "Force fault threshold on |force|.",
             persistent=True),
    Register("STATUS", 0x34, _A, U8, 1, "bits", 0, 0xFF, RO, 0, "Live status bits (see the STATUS table)."),
    Register("FAULTS", 0x35, _A, U8, 1, "bits", 0, 0xFF, RO, 0, "Latched fault bits (see the FAULTS table)."),
    Register("CLEAR_FAULTS", 0x36, _A, U8, 1, "bits", 0, 0xFF, WO, 0,
             "Write a mask: clears those latched faults."),
    # measurements (the same values telemetry carries)
    Register("POSITION", 0x38, _A, I16, _MM, "mm", -32_768, 32_767, RO, 0, "Encoder position."),
    Register("FORCE_ADC", 0x39, _A, I16, 1, "count", FORCE_ADC_MIN, FORCE_ADC_MAX, RO, 0,
             "Force ADC count n_p: force = 104.9074 - 0.8437 n_p N (eq 40)."),
    Register("PWM_APPLIED", 0x3A, _A, I16, 1, "PWM", -PWM_MAX, PWM_MAX, RO, 0,
             "PWM sent to the valves last tick."),
    # the non-volatile store of the persistent registers (protocol/nvstore.py)
    Register("NV_COMMAND", 0x3C, _A, U8, 1, "command", 1, int(max(NvCommand)), WO, int(NvCommand.SAVE),
             "Write 1 SAVE, 2 RESTORE or 3 ERASE (see NV_COMMAND); acts after the write's other registers "
             "are stored.", True),
    Register("NV_STATUS", 0x3D, _A, U8, 1, "enum", 0, int(max(NvStatus)), RO, int(NvStatus.BLANK),
             "What the store held at the last reset, RESTORE, SAVE or ERASE (see NV_STATUS)."),
    Register("NV_SAVES", 0x3E, _A, U32, 1, "saves", 0, U32_MAX, RO, 0,
             "SAVEs the store has taken since it was last erased (kept in its image)."),
    *_gain_bank("POSITION", POSITION_BANK, "Position", POSITION_DEFAULTS),
    *_gain_bank("FORCE", FORCE_BANK, "Force", FORCE_DEFAULTS),
    *_gain_bank("COMPLIANCE", COMPLIANCE_BANK, "Compliance (force)", COMPLIANCE_DEFAULTS),
    *_build(_A),
)  # fmt: skip

_B = DeviceKind.BRIDGE

BRIDGE_REGISTERS: Final[tuple[Register, ...]] = (
    *_identity(_B),
    Register("FRAMES_IN", 0x08, _B, U32, 1, "frames", 0, U32_MAX, RO, 0,
             "Valid frames received from the host."),
    Register("FRAMES_OUT", 0x09, _B, U32, 1, "frames", 0, U32_MAX, RO, 0, "Frames sent to the host."),
    Register("CRC_ERRORS", 0x0A, _B, U32, 1, "frames", 0, U32_MAX, RO, 0,
             "Host frames dropped for a bad CRC."),
    Register("FRAMING_ERRORS", 0x0B, _B, U32, 1, "frames", 0, U32_MAX, RO, 0,
             "Host frames dropped for any other decode error (COBS, size, type, length, address)."),
    Register("TELEMETRY_DROPPED", 0x0C, _B, U32, 1, "frames", 0, U32_MAX, RO, 0,
             "Telemetry frames not delivered (link backpressure)."),
    Register("SYNC_FAILED", 0x0D, _B, U32, 1, "writes", 0, U32_MAX, RO, 0,
             "Scheduled SyncWrites refused by a board when applied (e.g. FAULT_ACTIVE)."),
    Register("WRITES_SERVED", 0x0E, _B, U32, 1, "requests", 0, U32_MAX, RO, 0,
             "WriteRequests and SyncWrites served, to any device (a retry answered from the cache is not)."),
    Register("RETRIES_ANSWERED", 0x0F, _B, U32, 1, "requests", 0, U32_MAX, RO, 0,
             "Requests answered from the reply cache: retries, not served again."),
    Register("TELEMETRY_PERIOD", 0x10, _B, U16, 1, "ticks", 0, U16_MAX, RW, 0,
             "Telemetry period (0 = off); also set by StreamConfig."),
    Register("BAUD", 0x11, _B, U32, 1, "bit/s", 0, U32_MAX, RO, DEFAULT_BAUD,
             "UART bit rate (informational)."),
    Register("TIME_MODE", 0x12, _B, U8, 1, "enum", 0, int(max(TimeMode)), RW, int(TimeMode.REALTIME),
             "0 real time, 1 accelerated, 2 lockstep."),
    Register("SPEED_X100", 0x13, _B, U16, 0.01, "x", 1, U16_MAX, RW, 100,
             "Speed factor in accelerated mode (100 = real time)."),
    Register("CREDIT_TICKS", 0x14, _B, U16, 1, "ticks", 1, U16_MAX, WO, 1,
             "Lockstep: grant this many more ticks (adds to CREDIT_REMAINING)."),
    Register("CREDIT_REMAINING", 0x15, _B, U32, 1, "ticks", 0, U32_MAX, RO, 0,
             "Lockstep: granted ticks not yet run."),
    Register("TELEMETRY_BATCH", 0x16, _B, U8, 1, "ticks", 1, MAX_TELEMETRY_SAMPLES, RW, 1,
             "Most telemetry ticks one frame may carry (1 = a frame per telemetry tick): only whole ticks, "
             "every streamed board answered, at most MAX_TELEMETRY_SAMPLES samples (docs/protocol.md, "
             "\"Telemetry batching\")."),
    *_build(_B),
)  # fmt: skip

_X = DeviceKind.FIXTURE

FIXTURE_REGISTERS: Final[tuple[Register, ...]] = (
    *_identity(_X),
    Register("TARGET_BOARD", 0x10, _X, U8, 1, "address", ACTUATOR_ADDRESS_MIN, ACTUATOR_ADDRESS_MAX, RW,
             DEFAULT_ACTUATOR_ADDRESS, "Actuator board whose plant the fixture acts on."),
    Register("PAYLOAD_G", 0x11, _X, U16, PAYLOAD_SCALE_KG, "kg", 0, 20_000, RW, 0,
             "Payload mass hung on the rod (grams)."),
    Register("CLAMP", 0x12, _X, U8, 1, "bool", 0, 1, RW, 0, "0 free, 1 clamp the rod where it is."),
    Register("SUPPLY_KPA", 0x13, _X, U16, 1, "kPa", 100, 1_000, RW, 700, "Absolute supply pressure."),
    Register("LINK_DROP_PPM", 0x14, _X, U32, 1, "ppm", 0, PPM_MAX, RW, 0,
             "Probability (ppm) that the endpoint drops a byte, either direction."),
    Register("LINK_BER_PPM", 0x15, _X, U32, 1, "ppm", 0, PPM_MAX, RW, 0,
             "Bit error rate (ppm per bit) the endpoint applies to bytes, either direction."),
    Register("LINK_LATENCY_US", 0x16, _X, U32, 1, "us", 0, PPM_MAX, RW, 0, "Added one-way link latency."),
    Register("MOUNTING", 0x17, _X, U8, 1, "enum", 0, int(max(Mounting)), RO, int(Mounting.HORIZONTAL),
             "How TARGET_BOARD's cylinder is mounted: 0 horizontal, 1 vertical rod down, 2 vertical rod up."),
    Register("RESET", 0x18, _X, U8, 1, "command", 1, 1, WO, 1,
             "Write 1: TARGET_BOARD's plant to rest (its construction state), its board reset (the saved "
             "store restored, volatile state cleared: idle, faults clear), fixture settings to defaults."),
    *_build(_X),
)  # fmt: skip

REGISTER_TABLES: Final[dict[DeviceKind, tuple[Register, ...]]] = {
    DeviceKind.BRIDGE: BRIDGE_REGISTERS,
    DeviceKind.ACTUATOR: ACTUATOR_REGISTERS,
    DeviceKind.FIXTURE: FIXTURE_REGISTERS,
}
"""Device kind -> its registers, in address order."""
