"""Identification excitations from the board's own generator (section 2): square wave, rod free, for the
position model; PRBS with the rod clamped for the force model. The records feed ``bench.identify``."""

from __future__ import annotations

from types import MappingProxyType

from bench.experiments import registers as reg
from bench.experiments.common import SETTLE, hold_position, position_param, release_clamp, seconds_param
from bench.experiments.common import ticks as to_ticks
from bench.experiments.kind import ExperimentKind, Params
from bench.experiments.params import ParamError, ParamSpec
from bench.experiments.plan import Fixture, Plan, Record, Step, Write
from bench.report.kinds import excitation_report
from protocol.constants import PWM_MAX, ExcitationKind, Mode


def _pwm(name: str, register: str, doc: str, default: float) -> ParamSpec:
    lo, hi = reg.engineering_range(register)
    return ParamSpec(name, "int", "PWM", lo, hi, doc, default)


def _check_pwm_span(p: Params) -> None:
    if abs(p["offset_pwm"]) + p["amplitude_pwm"] > PWM_MAX:
        raise ParamError(
            "amplitude_pwm",
            f"offset {p['offset_pwm']} +- amplitude {p['amplitude_pwm']} leaves -{PWM_MAX}..{PWM_MAX} PWM",
        )


def _high_ticks(p: Params) -> int:
    """SQUARE_HIGH_TICKS for ``high_fraction`` f of the period P ticks: round(f P), 0 (the board's symmetric
    wave) for f = 0."""
    return round(p["high_fraction"] * to_ticks(p, "period_s"))


def _check_square(p: Params) -> None:
    _check_pwm_span(p)
    period = to_ticks(p, "period_s")
    lo, hi = reg.engineering_range(reg.SQUARE_PERIOD)
    if not lo <= period <= hi:
        raise ParamError("period_s", f"{period} ticks outside the SQUARE_PERIOD range {lo:g}..{hi:g} ticks")
    high = _high_ticks(p)
    if p["high_fraction"] > 0.0 and not 1 <= high <= period - 1:
        raise ParamError(
            "high_fraction",
            f"{p['high_fraction']!r} of {period} ticks is {high} ticks high: need 1..{period - 1} "
            "(0 for the symmetric wave)",
        )


def _build_square(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    duration = to_ticks(p, "duration_s")
    period = to_ticks(p, "period_s")
    excite = {
        reg.EXC_KIND: int(ExcitationKind.SQUARE),
        reg.SQUARE_PERIOD: period,
        reg.SQUARE_AMPLITUDE: p["amplitude_pwm"],
        reg.SQUARE_OFFSET: p["offset_pwm"],
        reg.SQUARE_HIGH_TICKS: _high_ticks(p),
        reg.MODE: int(Mode.EXCITATION),
    }
    hold = {reg.POSITION_SETPOINT: p["start_mm"], reg.MODE: int(Mode.POSITION)}
    steps: list[Step] = [*hold_position(0, p["start_mm"])]
    end = settle + duration
    if p["burst_periods"] == 0:
        steps.append(Write(settle, excite, "square wave on"))
    else:
        # bursts of whole periods, the rod brought back to start_mm between them: the rod is an integrator
        # whose extend and retract speeds differ, so a continuous wave drifts into an end stop unless its
        # duty is balanced for the rod at hand; bursts bound the drift whatever the balance
        burst = p["burst_periods"] * period
        recenter = to_ticks(p, "recenter_s")
        t = settle
        while t < end:
            steps.append(Write(t, excite, "square wave on"))
            if t + burst < end:
                steps.append(Write(t + burst, hold, "re-centre"))
            t += burst + recenter
    steps.append(Write(end, hold, "hold"))
    return Plan("ident_square", tuple(steps), Record(settle, duration), MappingProxyType(dict(p)))


IDENT_SQUARE = ExperimentKind(
    name="ident_square",
    doc="Square-wave PWM from the board's generator with the rod free, from start_mm (position model).",
    params={
        "start_mm": position_param("start_mm", "position held before the excitation (mid-stroke)"),
        "period_s": seconds_param("period_s", "square-wave period", minimum=0.02),
        "amplitude_pwm": _pwm("amplitude_pwm", reg.SQUARE_AMPLITUDE, "square-wave amplitude", 100),
        "offset_pwm": _pwm("offset_pwm", reg.SQUARE_OFFSET, "square-wave bias", 0),
        "high_fraction": ParamSpec(
            "high_fraction",
            "float",
            "1",
            0.0,
            1.0,
            "part of each period at offset + amplitude (SQUARE_HIGH_TICKS = round(fraction x period)); "
            "0 = the symmetric wave; 1 / (1 + retract/extend speed ratio) balances a full-duty wave",
            0.0,
        ),
        "burst_periods": ParamSpec(
            "burst_periods",
            "int",
            "periods",
            0,
            1000,
            "whole periods per burst, the rod re-centred at start_mm (position PFC-O) between bursts; "
            "0 = one continuous wave",
            0,
        ),
        "recenter_s": seconds_param("recenter_s", "time the rod is held at start_mm between bursts", 1.0),
        "duration_s": seconds_param("duration_s", "recorded time", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_square,
    check=_check_square,
    quantity="excitation",
    report=excitation_report(
        "position", "Identification data: square wave with the rod free (position model)"
    ),
)


def _check_prbs(p: Params) -> None:
    _check_pwm_span(p)
    if p["seed"] >= 1 << p["bits"]:
        raise ParamError(
            "seed", f"{p['seed']} does not fit the {p['bits']}-bit LFSR (must be < {1 << p['bits']})"
        )


def _build_prbs(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    duration = to_ticks(p, "duration_s")
    excite = {
        reg.EXC_KIND: int(ExcitationKind.PRBS),
        reg.PRBS_SEED: p["seed"],
        reg.PRBS_BITS: p["bits"],
        reg.PRBS_HOLD: p["hold_ticks"],
        reg.PRBS_AMPLITUDE: p["amplitude_pwm"],
        reg.PRBS_OFFSET: p["offset_pwm"],
        reg.MODE: int(Mode.EXCITATION),
    }
    steps = (
        *hold_position(0, p["clamp_mm"]),
        Fixture(settle, clamped=True, label="clamp rod"),
        Write(settle, excite, "PRBS on"),
        *release_clamp(settle + duration),
    )
    return Plan("ident_prbs", steps, Record(settle, duration), MappingProxyType(dict(p)))


_DEFAULT_SEED = 0xACE1
"""The board's PRBS_SEED default; the kind's default seed is it masked to the default register length."""
_DEFAULT_BITS = 10


def _int_register(name: str, register: str, doc: str, default: int | None = None) -> ParamSpec:
    lo, hi = reg.engineering_range(register)
    return ParamSpec(name, "int", reg.actuator_register(register).unit, lo, hi, doc, default)


IDENT_PRBS = ExperimentKind(
    name="ident_prbs",
    doc="PRBS PWM from the board's generator with the rod clamped at clamp_mm (force model).",
    params={
        "clamp_mm": position_param("clamp_mm", "rod position where the rod is clamped"),
        "seed": _int_register(
            "seed",
            reg.PRBS_SEED,
            "LFSR seed (nonzero, below 2^bits)",
            _DEFAULT_SEED & ((1 << _DEFAULT_BITS) - 1),
        ),
        "bits": _int_register(
            "bits", reg.PRBS_BITS, "LFSR register length (period 2^bits - 1)", _DEFAULT_BITS
        ),
        "hold_ticks": _int_register("hold_ticks", reg.PRBS_HOLD, "ticks each bit is held", 5),
        "amplitude_pwm": _pwm("amplitude_pwm", reg.PRBS_AMPLITUDE, "PRBS amplitude", 20),
        "offset_pwm": _pwm("offset_pwm", reg.PRBS_OFFSET, "PRBS bias (operating point)", 65),
        "duration_s": seconds_param("duration_s", "recorded time", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_prbs,
    check=_check_prbs,
    quantity="excitation",
    report=excitation_report("force", "Identification data: PRBS with the rod clamped (force model)"),
)

KINDS = (IDENT_SQUARE, IDENT_PRBS)
