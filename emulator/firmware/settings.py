"""The board's settings: every register value the firmware acts on, decoded once per accepted write.

The register file (:mod:`emulator.firmware.registers`) holds raw integers, as the MCU does. The tick never
reads it: after every accepted write the board decodes the registers into one :class:`BoardSettings`
(updated in place, so the modes holding it see the new values), and the tick reads plain attributes. A C
firmware does the same with a settings struct filled by a table-driven decode.

How to add a register
---------------------
1. One row in ``protocol/register_map.py`` (name, address, type, scale, range, default, doc). From that row
   alone the register exists everywhere: the board's register file holds it, host reads and writes are
   range-checked, ``protocol.export`` puts it in the C header and docs/protocol.md.
2. One field in :class:`BoardSettings` below, if the firmware acts on the value::

       valve_delay_ticks: Annotated[int, raw("VALVE_DELAY_TICKS")]

   ``raw`` keeps the integer (counts, PWM, ticks), ``scaled`` gives the engineering value raw * scale of
   the row, ``flag`` a bool (raw != 0), ``choice`` a member of the field's enumeration type. The field is
   decoded on every accepted write; the mode or check that uses it reads ``settings.valve_delay_ticks``.

A rule that relates the register to others (refused combinations) is one function in
:mod:`emulator.firmware.rules`; a value computed from several registers is a derived field, set in
:meth:`BoardSettings._derive`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, get_args, get_origin, get_type_hints

from emulator.firmware.actuation import command_limit, command_limit_counts, knee_command_limit
from emulator.firmware.pfc import PfcGains
from emulator.firmware.registers import RegisterFile
from emulator.firmware.safety import watchdog_ticks
from protocol.constants import POSITION_COUNT_MM, ControlLaw, DeviceKind, ExcitationKind
from protocol.register_map import (
    BANK_A,
    BANK_C,
    BANK_KC,
    BANK_KOB,
    BANK_N,
    BANK_PC,
    BANK_PSI,
    GAIN_BANKS,
)
from protocol.register_model import Register
from protocol.registers import by_name

_KIND = DeviceKind.ACTUATOR


@dataclass(frozen=True, slots=True)
class FromRegister:
    """Where a field of :class:`BoardSettings` comes from: one register, and how its raw value is decoded."""

    name: str
    decode: Callable[[int, Register, type], Any]


@dataclass(frozen=True, slots=True)
class FromBank:
    """Where a field of :class:`BoardSettings` comes from: one PFC-O gain bank (``GAIN_BANKS`` prefix), as
    decoded floats (:class:`emulator.firmware.pfc.PfcGains`) or, ``raw``, its registers' raw values."""

    prefix: str
    raw: bool = False


def raw(register: str) -> FromRegister:
    """The field holds the register's raw integer."""
    return FromRegister(register, lambda value, reg, kind: value)


def scaled(register: str) -> FromRegister:
    """The field holds the register's engineering value, raw * scale (in the row's unit)."""
    return FromRegister(register, lambda value, reg, kind: value * reg.scale)


def flag(register: str) -> FromRegister:
    """The field holds raw != 0."""
    return FromRegister(register, lambda value, reg, kind: value != 0)


def choice(register: str) -> FromRegister:
    """The field holds the raw value as a member of the field's enumeration type."""
    return FromRegister(register, lambda value, reg, kind: kind(value))


def bank(prefix: str) -> FromBank:
    """The field holds the gain bank ``prefix`` as :class:`emulator.firmware.pfc.PfcGains`."""
    return FromBank(prefix)


def bank_raw(prefix: str) -> FromBank:
    """The field holds the raw values of the gain bank ``prefix``'s registers, in address order (what the
    fixed-point controller decodes: :mod:`emulator.firmware.pfc_fixed`)."""
    return FromBank(prefix, raw=True)


def decode_bank(regs: RegisterFile, prefix: str) -> PfcGains:
    """The gain bank ``prefix`` ("POSITION", "FORCE" or "COMPLIANCE") as floats.

    Each bank has the layout of ``protocol.register_map``: A1..A3, C1..C3, KC1..KC3, PC, KOB1..KOB3, PSI, N,
    each engineering value = raw * scale.
    """
    base = GAIN_BANKS[prefix]

    def triple(offset: int) -> tuple[float, float, float]:
        return (
            regs.engineering(base + offset),
            regs.engineering(base + offset + 1),
            regs.engineering(base + offset + 2),
        )

    return PfcGains(
        a=triple(BANK_A),
        b=triple(BANK_C),
        kc=triple(BANK_KC),
        pc=regs.engineering(base + BANK_PC),
        kob=triple(BANK_KOB),
        psi=regs.engineering(base + BANK_PSI),
        n=regs.raw(base + BANK_N),
    )


_FORCE_SETPOINT = by_name("FORCE_SETPOINT", _KIND)


@dataclass(slots=True, init=False, eq=False)
class BoardSettings:
    """What the firmware reads from its registers, decoded (see the module doc to add one).

    ``quantised`` is not a register: False on a board built with ``ideal_io`` (the verification
    configuration), whose command limits are not rounded down to whole PWM counts.
    """

    quantised: bool

    # -- modes and setpoints -----------------------------------------------------------------------------
    control_law: Annotated[ControlLaw, choice("CONTROL_LAW")]
    pwm_open_loop: Annotated[int, raw("PWM_OPEN_LOOP")]
    position_setpoint_mm: Annotated[float, scaled("POSITION_SETPOINT")]
    position_setpoint_counts: Annotated[int, raw("POSITION_SETPOINT")]
    force_setpoint_n: Annotated[float, scaled("FORCE_SETPOINT")]
    force_setpoint_raw: Annotated[int, raw("FORCE_SETPOINT")]

    # -- compliance, eq (41)-(42) ------------------------------------------------------------------------
    ks_raw: Annotated[int, raw("KS")]
    ki_raw: Annotated[int, raw("KI")]
    compliance_i_limit_raw: Annotated[int, raw("COMPLIANCE_I_LIMIT")]

    # -- valves ------------------------------------------------------------------------------------------
    pwm_limit: Annotated[int, raw("PWM_LIMIT")]
    deadzone_pwm: Annotated[int, raw("PWM_DEADZONE")]
    position_deadband_counts: Annotated[int, raw("POSITION_DEADBAND")]
    knee_command: Annotated[int, raw("POSITION_KNEE_COMMAND")]
    knee_pwm: Annotated[int, raw("POSITION_KNEE_PWM")]
    force_dither: Annotated[bool, flag("FORCE_PWM_DITHER")]

    # -- excitation generator ----------------------------------------------------------------------------
    excitation_kind: Annotated[ExcitationKind, choice("EXC_KIND")]
    prbs_seed: Annotated[int, raw("PRBS_SEED")]
    prbs_bits: Annotated[int, raw("PRBS_BITS")]
    prbs_hold_ticks: Annotated[int, raw("PRBS_HOLD")]
    prbs_amplitude_pwm: Annotated[int, raw("PRBS_AMPLITUDE")]
    prbs_offset_pwm: Annotated[int, raw("PRBS_OFFSET")]
    square_period_ticks: Annotated[int, raw("SQUARE_PERIOD")]
    square_amplitude_pwm: Annotated[int, raw("SQUARE_AMPLITUDE")]
    square_offset_pwm: Annotated[int, raw("SQUARE_OFFSET")]
    square_high_ticks: Annotated[int, raw("SQUARE_HIGH_TICKS")]

    # -- safety ------------------------------------------------------------------------------------------
    watchdog_ms: Annotated[int, raw("WATCHDOG_MS")]
    soft_min_counts: Annotated[int, raw("SOFT_MIN")]
    soft_max_counts: Annotated[int, raw("SOFT_MAX")]
    soft_min_mm: Annotated[float, scaled("SOFT_MIN")]
    soft_max_mm: Annotated[float, scaled("SOFT_MAX")]
    force_limit_raw: Annotated[int, raw("FORCE_LIMIT")]

    # -- gain banks (written only while idle) ------------------------------------------------------------
    position_gains: Annotated[PfcGains, bank("POSITION")]
    force_gains: Annotated[PfcGains, bank("FORCE")]
    compliance_gains: Annotated[PfcGains, bank("COMPLIANCE")]
    position_bank_raw: Annotated[tuple[int, ...], bank_raw("POSITION")]
    force_bank_raw: Annotated[tuple[int, ...], bank_raw("FORCE")]
    compliance_bank_raw: Annotated[tuple[int, ...], bank_raw("COMPLIANCE")]

    # -- derived -----------------------------------------------------------------------------------------
    command_limit: float
    """Largest force-loop command |u| whose dead-zone compensated duty stays within PWM_LIMIT."""
    position_command_limit: float
    """The same through the position mode's valve characteristic (the knee)."""
    command_limit_counts: int
    """``command_limit`` as the board computes it: the largest whole command, exactly."""
    position_command_limit_counts: int
    """``position_command_limit`` as the board computes it."""
    position_target_mm: float
    """POSITION_SETPOINT clamped to [SOFT_MIN, SOFT_MAX]: the position mode's reference and the compliance
    target, so neither ever asks to leave the soft stroke."""
    position_target_counts: int
    """The target in encoder counts, as telemetry reports the position mode's setpoint."""
    compliance_force_limit_raw: int
    """Bound on the compliance force reference (raw 0.01 N): FORCE_LIMIT, or the largest force setpoint when
    the force supervision is off (0), so the reference never asks for a force the supervision would trip
    on."""
    watchdog_ticks: int
    """WATCHDOG_MS in whole ticks, rounded up (0 = off)."""

    def __init__(self, regs: RegisterFile, *, quantised: bool = True) -> None:
        self.quantised = quantised
        self.decode(regs)

    def decode(self, regs: RegisterFile) -> None:
        """Re-read every field from ``regs`` (after each accepted write; never per tick)."""
        for name, address, reg, kind, source in _FIELDS:
            setattr(self, name, source.decode(regs.raw(address), reg, kind))
        for name, source in _BANKS:
            if source.raw:
                base = GAIN_BANKS[source.prefix]
                setattr(self, name, tuple(regs.raw(base + i) for i in range(BANK_N + 1)))
            else:
                setattr(self, name, decode_bank(regs, source.prefix))
        self._derive()

    def _derive(self) -> None:
        self.command_limit = command_limit(self.pwm_limit, self.deadzone_pwm, quantised=self.quantised)
        self.position_command_limit = knee_command_limit(
            self.pwm_limit, self.deadzone_pwm, self.knee_command, self.knee_pwm, quantised=self.quantised
        )
        self.command_limit_counts = command_limit_counts(self.pwm_limit, self.deadzone_pwm)
        self.position_command_limit_counts = command_limit_counts(
            self.pwm_limit, self.deadzone_pwm, self.knee_command, self.knee_pwm
        )
        counts = self.position_setpoint_counts
        if counts < self.soft_min_counts:
            counts = self.soft_min_counts
        elif counts > self.soft_max_counts:
            counts = self.soft_max_counts
        self.position_target_counts = counts
        self.position_target_mm = counts * POSITION_COUNT_MM
        limit = self.force_limit_raw
        self.compliance_force_limit_raw = limit if limit > 0 else _FORCE_SETPOINT.maximum
        self.watchdog_ticks = watchdog_ticks(self.watchdog_ms)


def _sources() -> tuple[
    tuple[tuple[str, int, Register, type, FromRegister], ...], tuple[tuple[str, FromBank], ...]
]:
    """The decode tables of :class:`BoardSettings`, from its annotations: (field, register address,
    register row, field type, source) of each register field, (field, source) of each bank field."""
    registers, banks = [], []
    for name, hint in get_type_hints(BoardSettings, include_extras=True).items():
        if get_origin(hint) is not Annotated:
            continue
        kind, *extras = get_args(hint)
        for source in extras:
            if isinstance(source, FromRegister):
                reg = by_name(source.name, _KIND)
                registers.append((name, reg.address, reg, kind, source))
            elif isinstance(source, FromBank):
                banks.append((name, source))
    return tuple(registers), tuple(banks)


_FIELDS, _BANKS = _sources()
