"""What a board's numbers mean to the person at the page: modes, setpoint units, faults and how to clear them.

The definitions are the protocol's (:mod:`protocol.constants` docs, :data:`protocol.values.
TELEMETRY_SETPOINT_UNIT`); this module adds what a page needs beside them - which axis a mode's setpoint
belongs on and what it is called there, and for each fault what it did to the board, why it latches on an
emulator, and how to clear it - and sends it once, in the page's welcome, so the page holds no table of
its own.
"""

from __future__ import annotations

from typing import Any, Final

from protocol.constants import FAULT_DOCS, MODE_DOCS, STATUS_DOCS, FaultBit, Mode, StatusBit
from protocol.values import TELEMETRY_SETPOINT_UNIT

SETPOINT_LABELS: Final[dict[Mode, str]] = {
    Mode.POSITION: "target",
    Mode.FORCE: "force setpoint",
    Mode.COMPLIANCE: "r_F",
    Mode.OPEN_LOOP: "open-loop PWM",
}
"""What a mode's telemetry setpoint is, as a plot's legend names it (compliance: the inner force loop's
reference r_F of eq (41)-(42), in N; its position target x_d is POSITION_SETPOINT, read apart)."""

COMPLIANCE_REGISTERS: Final = ("POSITION_SETPOINT", "KS", "KI")
"""What a compliance tile shows beside the samples (target x_d, stiffness ks, integral gain kI)."""

EFFECTS: Final[dict[FaultBit, str]] = {
    FaultBit.WATCHDOG: "The host stopped talking while the board was active: the board put itself idle.",
    FaultBit.SOFT_LIMIT: "The rod left the soft limits while active: the board put itself idle.",
    FaultBit.FORCE_LIMIT: "The force exceeded FORCE_LIMIT while active: the board put itself idle.",
    FaultBit.SENSOR: "A sensor reading was implausible: the board put itself idle.",
    FaultBit.OVERRUN: (
        "A warning only, the loop kept running: one tick started more than one Ts (10 ms) late. On the "
        "emulator this is the host machine, not the controller: the emulator's process was not scheduled in "
        "time (a loaded machine, other programs on its cores), and MAX_TICK_LATENESS_US says by how much. On "
        "a real board it means the control loop overran its period."
    ),
}
"""What each latched fault did to the board (protocol.constants.FAULT_DOCS defines it)."""

BLOCKING: Final = FaultBit.WATCHDOG | FaultBit.SOFT_LIMIT | FaultBit.FORCE_LIMIT | FaultBit.SENSOR
"""Latched faults that refuse every active mode (FAULT_ACTIVE) until cleared; OVERRUN does not
(docs/protocol.md, FAULTS bits)."""

CLEAR_HOW: Final = (
    "Once the cause is gone, clear it: the tile's 'clear faults' button when the dashboard was started with "
    "--enable-commands for this board, else pneumo-bench set --port URL --board {board} --clear-faults "
    "(CLEAR_FAULTS = 255)."
)


def describe_modes() -> dict[str, dict[str, Any]]:
    """Every mode by code: its name, what it does, its telemetry setpoint's unit and legend label."""
    return {
        str(int(mode)): {
            "name": mode.name.lower(),
            "doc": MODE_DOCS[mode],
            "setpoint_unit": TELEMETRY_SETPOINT_UNIT.get(mode, "PWM"),
            "setpoint_label": SETPOINT_LABELS.get(mode, "setpoint"),
        }
        for mode in Mode
    }


def describe_faults() -> dict[str, dict[str, Any]]:
    """Every fault bit by value: name, definition, effect, whether it blocks active modes, how to clear."""
    return {
        str(int(bit)): {
            "name": bit.name,
            "doc": FAULT_DOCS[bit],
            "effect": EFFECTS[bit],
            "blocking": bool(bit & BLOCKING),
            "clear": CLEAR_HOW,
        }
        for bit in FaultBit
        if bit.name
    }


def describe_status() -> dict[str, dict[str, str]]:
    return {str(int(bit)): {"name": bit.name, "doc": STATUS_DOCS[bit]} for bit in StatusBit if bit.name}


def welcome_tables() -> dict[str, Any]:
    """What the page's welcome carries to explain the boards."""
    return {
        "modes": describe_modes(),
        "faults": describe_faults(),
        "status_bits": describe_status(),
        "compliance_registers": list(COMPLIANCE_REGISTERS),
    }
