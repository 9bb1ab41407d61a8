"""What a campaign's columns leave out of the working configuration, said when it is checked or run.

The working configuration is the valve handling of the built-in paper campaign's experiment column
(``bench/campaigns/paper.toml``): the valves calibrated before the first run (``calibrate_valves``) and the
register settings of that column and of its ``[device]`` table that are not gain banks. A user's own
campaign gets none of them unless it says so, and runs with the board's defaults instead (on the emulator,
the firmware's): the dead zone uncompensated, no deadband, no force-loop dither. That is a legitimate
choice (the paper's own law runs that way), so nothing is refused; but it is stated, so a larger
steady-state error is not taken for the controller's. A column that sets a compensation register itself
chose its valve handling and is not told about calibration.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache

from bench.campaign.schema import CampaignSpec
from protocol.constants import GAIN_BANK_SIZE
from protocol.register_map import GAIN_BANKS
from protocol.registers import by_name

WORKING_CAMPAIGN = "paper"
WORKING_COLUMN = "experiment"

COMPENSATION_REGISTERS: tuple[str, ...] = ("PWM_DEADZONE", "POSITION_KNEE_COMMAND", "POSITION_KNEE_PWM")
"""The registers a valve calibration writes (docs/calibration.md): a column setting one of them has chosen
its valve compensation itself."""


@dataclass(frozen=True, slots=True)
class Difference:
    """One setting a column runs without, against the working configuration."""

    column: str
    setting: str
    """``calibrate_valves`` or a register name."""
    working: str
    """Its value in the working configuration, as the campaign file writes it."""
    runs_with: str
    """What the column runs with instead."""

    def message(self) -> str:
        return (
            f"column '{self.column}': {self.setting} is {self.runs_with}; "
            f"the working configuration has {self.setting} = {self.working}"
        )


def _is_bank_register(name: str) -> bool:
    """A gain bank's register: the designs, not the valve handling."""
    address = by_name(name).address
    return any(start <= address < start + GAIN_BANK_SIZE for start in GAIN_BANKS.values())


def _format(name: str, value: float) -> str:
    register = by_name(name)
    unit = f" {register.unit}" if register.unit not in ("", "enum", "bool") else ""
    return f"{value:g}{unit}"


@cache
def working_settings() -> tuple[bool, Mapping[str, float]]:
    """(calibrate_valves, register settings) of the working configuration, read from the built-in paper
    campaign: its experiment column's registers and its ``[device]`` registers that are not gain banks."""
    from bench.campaign.loader import load_campaign
    from bench.campaigns import resolve_campaign

    paper = load_campaign(resolve_campaign(WORKING_CAMPAIGN))
    column = paper.column(WORKING_COLUMN)
    device = {k: v for k, v in paper.registers.items() if not _is_bank_register(k)}
    return column.calibrate_valves, {**device, **column.registers}


def differences(spec: CampaignSpec) -> tuple[Difference, ...]:
    """Every setting of the working configuration that some run of a column of ``spec`` on the nonlinear
    plant (or on hardware) does not set and whose default differs, and a column without valve calibration
    that sets no compensation register. A setting the campaign gives, whatever its value, is its choice."""
    calibrate, registers = working_settings()
    out: list[Difference] = []
    for column in spec.columns:
        if column.plant == "linear":  # eq (6)/(7): no valves to compensate
            continue
        runs = [r for r in spec.runs() if r.column == column.name]
        if not runs:
            continue
        compensated = all(any(k in r.registers for k in COMPENSATION_REGISTERS) for r in runs)
        if calibrate and not column.calibrate_valves and not compensated:
            runs_with = "false: the valves' dead zone and speed characteristic are not compensated"
            out.append(Difference(column.name, "calibrate_valves", "true", runs_with))
        for name, value in registers.items():
            register = by_name(name)
            board_default = register.default * register.scale
            unset = any(name not in r.registers for r in runs)
            if unset and abs(board_default - value) > register.scale / 2:
                runs_with = f"not set: the board's default {_format(name, board_default)} is used"
                out.append(Difference(column.name, name, _format(name, value), runs_with))
    return tuple(out)


def advice(spec: CampaignSpec) -> list[str]:
    """The lines ``campaign check`` and ``campaign run`` print about ``spec``'s differences (none: [])."""
    found = differences(spec)
    if not found:
        return []
    return [
        *(f"note: {d.message()}" for d in found),
        f"note: the working configuration is the [columns.{WORKING_COLUMN}] and [device] tables of the "
        f"built-in '{WORKING_CAMPAIGN}' campaign (bench/campaigns/{WORKING_CAMPAIGN}.toml, its comments say "
        "why each is set; docs/calibration.md): copy those settings into the column to run as it does",
    ]
