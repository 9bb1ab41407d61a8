"""Constants of the emulated board and its plant: the one constants module of ``emulator/``.

Organised in sections; SI units unless the name says otherwise. Physical parameter *sets* (a cylinder,
its valves, the paper's identified models) are data in :mod:`emulator.plant.params`, not here.
"""

from __future__ import annotations

# ---------------------------------------------------------------------------------------------------------
# Physical constants
# ---------------------------------------------------------------------------------------------------------
GRAVITY_M_S2: float = 9.81
"""Standard gravity; docs/paper.md: Table 3 uses 9.81 m/s^2 (the text's 9.8 is not used)."""

ATMOSPHERE_PA: float = 101_325.0
"""Standard atmosphere, absolute pressure of the exhaust and of the rod side's outside."""

R_AIR_J_KG_K: float = 287.05
"""Specific gas constant of dry air."""

T_REF_K: float = 293.15
"""ISO 8778 standard reference atmosphere temperature T0 (20 C), used by ISO 6358 flow."""

RHO_REF_KG_M3: float = 1.185
"""ISO 8778 standard reference atmosphere density rho0 (20 C, 100 kPa, 65 % RH)."""

DM3_S_BAR_TO_M3_S_PA: float = 1e-3 / 1e5
"""Unit conversion of an ISO 6358 sonic conductance from dm^3/(s bar) to m^3/(s Pa)."""

MM_PER_M: float = 1000.0
"""Millimetres per metre."""

M3_PER_CM3: float = 1e-6
"""Cubic metres per cubic centimetre."""

# ---------------------------------------------------------------------------------------------------------
# Board timing and actuation
# ---------------------------------------------------------------------------------------------------------
SAMPLE_TIME_S: float = 0.01
"""Control sample time Ts of the paper (section 2)."""

PWM_MAX: int = 255
"""8-bit PWM duty magnitude; the signed duty is clipped to -PWM_MAX..PWM_MAX."""

# ---------------------------------------------------------------------------------------------------------
# Sensors: encoder and force ADC (eq 40)
# ---------------------------------------------------------------------------------------------------------
ENCODER_MM_PER_COUNT: float = 0.01
"""KOGANEI-ZMAIR optical encoder pitch: 0.01 mm per count (section 2)."""

FORCE_ADC_OFFSET_N: float = 104.9074
"""Eq (40): Y = 104.9074 - 0.8437 n_p, the force in N at ADC count n_p = 0."""

FORCE_ADC_N_PER_COUNT: float = 0.8437
"""Eq (40): newtons per ADC count (the force falls as the count rises)."""

FORCE_ADC_COUNT_MIN: int = -1024
"""Lowest count of the PSoC's signed 11-bit delta-sigma ADC."""

FORCE_ADC_COUNT_MAX: int = 1023
"""Highest count of the PSoC's signed 11-bit delta-sigma ADC."""

# ---------------------------------------------------------------------------------------------------------
# Plant numerics (safety nets and limits of the physical model, not physics)
# ---------------------------------------------------------------------------------------------------------
PRESSURE_FLOOR_FRACTION: float = 0.05
"""Chamber pressures are kept >= this fraction of atmosphere (a safety net; the scheme stays positive)."""

PRESSURE_CEILING_FACTOR: float = 4.0
"""Chamber pressures are kept <= this multiple of the supply (a safety net far above any physical state:
compression by the piston can raise the rod chamber above supply by the area ratio A1/A2 at most
for loads the actuator itself produces)."""

MIN_STEP_S: float = 1e-7
"""Shortest integration segment: valve windows shorter than this are merged into their neighbours."""

# ---------------------------------------------------------------------------------------------------------
# Endpoints (pty, TCP), byte pacing, link faults and device time (emulator/endpoints, emulator/devicetime)
# ---------------------------------------------------------------------------------------------------------


UART_BITS_PER_BYTE: int = 10
"""8N1 framing: one start bit, 8 data bits, one stop bit; a line at B baud carries B/10 bytes/s."""


US_PER_S: float = 1e6
"""Microseconds per second."""

MS_PER_S: float = 1e3
"""Milliseconds per second."""


# ---------------------------------------------------------------------------------------------------------
# Firmware (emulator/firmware) and the bridge's I2C bus (emulator/bus)
# ---------------------------------------------------------------------------------------------------------
PFC_DEGENERATE_GAIN: float = 1e-12
"""|A(1)| or |B(1)| below this is treated as zero when the PFC state is reset at rest (a pure integrator has
no rest state under a nonzero input; a model with B(1) = 0 has no rest state showing a nonzero output)."""

PRBS_TAPS: dict[int, tuple[int, ...]] = {
    2: (2, 1),
    3: (3, 2),
    4: (4, 3),
    5: (5, 3),
    6: (6, 5),
    7: (7, 6),
    8: (8, 6, 5, 4),
    9: (9, 5),
    10: (10, 7),
    11: (11, 9),
    12: (12, 11, 10, 4),
    13: (13, 12, 11, 8),
    14: (14, 13, 12, 2),
    15: (15, 14),
    16: (16, 15, 13, 4),
}
"""Exponents of a primitive feedback polynomial x^n + ... + 1 per LFSR length n (the common tables of maximal
LFSRs, e.g. Xilinx XAPP052); each gives the maximal period 2^n - 1 (checked by tests/firmware)."""

ENCODER_JUMP_COUNTS: int = 1000
"""An encoder change of more than 10 mm in one 10 ms tick (1 m/s, six times the actuator's top speed) is a
sensor fault."""

STALL_TICKS: int = 20
"""Ticks without an encoder change, with the duty beyond the dead zone, before STATUS shows STALLED."""

FIRMWARE_VERSION: tuple[int, int, int] = (1, 0, 0)
"""Emulated actuator and bridge firmware version (major, minor, patch), reported by IdentifyReply."""

BOARD_ID_BASE: int = 0x5045_0000
"""An emulated actuator board's BOARD_ID is this plus its I2C address ("PE" for pneumo emulator)."""
