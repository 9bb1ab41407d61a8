"""Valve actuation: the PWM limit, rounding to the 8-bit PWM, and valve dead-zone compensation.

The two on/off valves are driven by a signed 8-bit duty p in -255..255 (+p pulses valve 1, -p valve 2).
A pulse shorter than the valve's opening delay never opens it, so the valves have a dead zone of dz counts
(docs/plant.md, The physical plant). In the closed-loop modes the firmware compensates it by mapping the
controller's command u to the duty (docs/plant.md, Closed loop against the paper)

    p = 0                                        if u = 0,
    p = sign(u) (dz + |u| (255 - dz) / 255)      otherwise,

so that the effective valve opening is (nearly) linear in u. Open-loop and excitation duties are sent raw,
so that identification sees the raw valve. The PWM_LIMIT register bounds the duty sent to the valves; in the
closed-loop modes that is the command limit u_lim = deadzone_unmap(PWM_LIMIT, dz) before the mapping
(:func:`command_limit`), so the clamped command the observer sees and the duty the valves get agree.

Valve characteristic compensation (position mode, registers POSITION_KNEE_COMMAND / POSITION_KNEE_PWM).
The dead-zone map above makes the valve opening linear in u, but the free rod's speed is not linear in the
opening: with 3/2 valves the pulsed chamber fills during the pulse and exhausts for the rest of the period,
so its mean pressure, and the speed, saturate long before full duty (docs/plant.md, "Closed loop against the
paper": the default plant reaches 120 mm/s at duty 100 and 166 mm/s at 255). The position model (eq 6) was
identified with a +-255 square wave, so its velocity gain (0.61 mm/s per count) is the full-duty secant: at
small commands the plant is about 3.5 times faster than the model and the position loop overshoots. The
usual firmware remedy is the inverse of the measured static characteristic, here piecewise linear through
a knee (u_k, p_k) measured on the bench (the duty p_k at which the open-loop speed equals the model's speed
for the command u_k):

    p = 0                                                    if u = 0,
    p = sign(u) (dz + |u| (p_k - dz) / u_k)                  if 0 < |u| <= u_k,
    p = sign(u) (p_k + (|u| - u_k) (255 - p_k) / (255 - u_k))  if |u| > u_k,

continuous, strictly increasing, and 255 at |u| = 255 (:func:`knee_map`; u_k = 0 is the plain dead-zone map).

Deadband near the setpoint (position mode, register POSITION_DEADBAND): within |r - y| <= band the command is
0 (both valves de-energised, the rod held by its friction) and the model is fed that 0 (it is the command
applied). On-off valves cannot make the sub-count corrections a linear law asks for near the setpoint; an
error band in which the valves rest is the standard cure for the resulting limit cycle (hunting) around the
setpoint, at the price of a steady-state error of at most the band (:func:`in_deadband`).

PWM dither by error feedback (force loop: force and compliance modes, register FORCE_PWM_DITHER). The law's
command is rounded to a whole PWM count before the internal model sees it. With the offset-free law
(:mod:`emulator.firmware.pfc`) every stationary regime satisfies, averaged over N ticks,

    Pc mean(r - y) = mean(u_law - u_applied) + O(1/N),

because -(Kc - Pc C) (I - A)^-1 B = 1: the mean control error is the mean rounding residual divided by Pc.
Near a setpoint between two force ADC counts (0.8437 N, eq 40) the loop dithers between the counts, and the
residual of plain rounding does not average out (up to 0.5 / Pc = 0.37 N with the paper's force gains,
0.46 % of an 80 N step). Carrying the residual to the next tick (first-order error feedback, as sigma-delta
PWM extends an 8-bit timer's resolution),

    u_applied(k) = round(u_law(k) + rho(k)),   rho(k+1) = u_law(k) + rho(k) - u_applied(k),   |rho| <= 1/2,

makes the applied commands sum to the law's commands to within half a count, so the mean control error over
N ticks is at most 1 / (2 N Pc) (:func:`dither_round`). The residual starts at 0 on every mode entry.
"""

from __future__ import annotations

import math

from protocol.constants import PWM_MAX


def clamp(value: float, limit: float) -> float:
    """``value`` clamped to [-limit, limit] (limit >= 0)."""
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value


def round_pwm(value: float) -> int:
    """Nearest integer duty, halves rounded away from zero (as the PSoC's fixed-point rounding does)."""
    if value >= 0.0:
        return int(value + 0.5)
    return -int(0.5 - value)


def deadzone_map(command: float, deadzone_pwm: float) -> float:
    """Duty for a controller command: 0 -> 0, else sign(u) (dz + |u| (255 - dz) / 255) (see module doc)."""
    if command == 0.0:
        return 0.0
    if command > 0.0:
        return deadzone_pwm + command * (PWM_MAX - deadzone_pwm) / PWM_MAX
    return -deadzone_pwm + command * (PWM_MAX - deadzone_pwm) / PWM_MAX


def deadzone_unmap(duty: float, deadzone_pwm: float) -> float:
    """The command whose :func:`deadzone_map` is ``duty`` (0 inside the dead zone |p| <= dz).

    sign(p) (|p| - dz) 255 / (255 - dz); used for the command limit and for a bumpless switch from a raw
    open-loop duty into a compensated closed-loop mode.
    """
    magnitude = abs(duty) - deadzone_pwm
    if magnitude <= 0.0:
        return 0.0
    command = magnitude * PWM_MAX / (PWM_MAX - deadzone_pwm)
    return command if duty > 0.0 else -command


def command_limit(pwm_limit: int, deadzone_pwm: int, quantised: bool) -> float:
    """Largest controller command |u| whose compensated duty stays within ``pwm_limit``.

    deadzone_unmap(pwm_limit, dz), rounded down to a whole PWM count when the command is quantised.
    """
    limit = deadzone_unmap(float(pwm_limit), float(deadzone_pwm))
    return float(math.floor(limit)) if quantised else limit


def knee_map(command: float, deadzone_pwm: float, knee_command: float, knee_pwm: float) -> float:
    """Duty for a command through the piecewise-linear valve characteristic inverse (see the module doc).

    ``knee_command`` u_k = 0 turns the knee off (plain :func:`deadzone_map`). Requires, when on,
    0 < u_k < 255 and dz < p_k < 255 (the board refuses other register values).
    """
    if knee_command <= 0.0:
        return deadzone_map(command, deadzone_pwm)
    if command == 0.0:
        return 0.0
    magnitude = abs(command)
    if magnitude <= knee_command:
        duty = deadzone_pwm + magnitude * (knee_pwm - deadzone_pwm) / knee_command
    else:
        duty = knee_pwm + (magnitude - knee_command) * (PWM_MAX - knee_pwm) / (PWM_MAX - knee_command)
    return duty if command > 0.0 else -duty


def knee_unmap(duty: float, deadzone_pwm: float, knee_command: float, knee_pwm: float) -> float:
    """The command whose :func:`knee_map` is ``duty`` (0 inside the dead zone |p| <= dz); u_k = 0: plain."""
    if knee_command <= 0.0:
        return deadzone_unmap(duty, deadzone_pwm)
    magnitude = abs(duty)
    if magnitude <= deadzone_pwm:
        return 0.0
    if magnitude <= knee_pwm:
        command = (magnitude - deadzone_pwm) * knee_command / (knee_pwm - deadzone_pwm)
    else:
        command = knee_command + (magnitude - knee_pwm) * (PWM_MAX - knee_command) / (PWM_MAX - knee_pwm)
    return command if duty > 0.0 else -command


def knee_command_limit(
    pwm_limit: int, deadzone_pwm: int, knee_command: int, knee_pwm: int, quantised: bool
) -> float:
    """Largest command |u| whose :func:`knee_map` duty stays within ``pwm_limit`` (floored when quantised)."""
    limit = knee_unmap(float(pwm_limit), float(deadzone_pwm), float(knee_command), float(knee_pwm))
    return float(math.floor(limit)) if quantised else limit


def knee_valid(deadzone_pwm: int, knee_command: int, knee_pwm: int) -> bool:
    """Whether the knee registers describe a valid characteristic: off (u_k = 0), or 0 < u_k < 255 and
    dz < p_k < 255 (so that the map is continuous and strictly increasing)."""
    if knee_command == 0:
        return True
    return 0 < knee_command < PWM_MAX and deadzone_pwm < knee_pwm < PWM_MAX


def in_deadband(error: float, band: float) -> bool:
    """Whether the error lies in the deadband |e| <= band (band <= 0: no deadband)."""
    return band > 0.0 and -band <= error <= band


def dither_round(command: float, residual: float, limit: float) -> int:
    """round(u + rho) clamped to [-limit, limit]: the applied command of the error-feedback PWM dither.

    ``residual`` rho is the previous tick's u + rho - u_applied (see the module doc); the caller keeps it.
    The clamp matters only when |u| is at the (whole-count) limit and rho would round past it.
    """
    applied = round_pwm(command + residual)
    if applied > limit:
        return int(limit)
    if applied < -limit:
        return -int(limit)
    return applied


# -- the same maps in whole counts, as the board computes them (exact integers) ------------------------------
# The closed-loop modes apply whole-count commands, so the maps above followed by round_pwm are exact
# rationals rounded once: computed here in integers (halves away from zero), the same bits as the C99 core's
# (firmware/src/pn_actuation.c) on every target. The float forms above stay for the ideal_io verification
# board.


def _round_ratio(num: int, den: int) -> int:
    q = (2 * abs(num) + den) // (2 * den)
    return -q if num < 0 else q


def deadzone_map_counts(command: int, deadzone_pwm: int) -> int:
    """round_pwm(deadzone_map(u, dz)) for a whole-count command u, exactly."""
    if command == 0:
        return 0
    duty = _round_ratio(deadzone_pwm * PWM_MAX + abs(command) * (PWM_MAX - deadzone_pwm), PWM_MAX)
    return duty if command > 0 else -duty


def knee_map_counts(command: int, deadzone_pwm: int, knee_command: int, knee_pwm: int) -> int:
    """round_pwm(knee_map(u, dz, u_k, p_k)) for a whole-count command u, exactly."""
    if knee_command <= 0:
        return deadzone_map_counts(command, deadzone_pwm)
    if command == 0:
        return 0
    magnitude = abs(command)
    if magnitude <= knee_command:
        duty = _round_ratio(deadzone_pwm * knee_command + magnitude * (knee_pwm - deadzone_pwm), knee_command)
    else:
        duty = _round_ratio(
            knee_pwm * (PWM_MAX - knee_command) + (magnitude - knee_command) * (PWM_MAX - knee_pwm),
            PWM_MAX - knee_command,
        )
    return duty if command > 0 else -duty


def unmap_numerator(duty: int, deadzone_pwm: int, knee_command: int, knee_pwm: int) -> int:
    """The command whose (knee) map is ``duty`` (:func:`knee_unmap`; u_k = 0: :func:`deadzone_unmap`) is
    exactly this numerator over :func:`unmap_denominator`, signed: a bumpless entry's previous command.
    (Two functions, not a pair: the tick builds no container, tests/firmware/test_fw_allocation.py.)"""
    magnitude = abs(duty)
    if magnitude <= deadzone_pwm:
        return 0
    if knee_command <= 0:
        num = (magnitude - deadzone_pwm) * PWM_MAX
    elif magnitude <= knee_pwm:
        num = (magnitude - deadzone_pwm) * knee_command
    else:
        num = knee_command * (PWM_MAX - knee_pwm) + (magnitude - knee_pwm) * (PWM_MAX - knee_command)
    return -num if duty < 0 else num


def unmap_denominator(duty: int, deadzone_pwm: int, knee_command: int, knee_pwm: int) -> int:
    """The denominator of :func:`unmap_numerator` (positive)."""
    magnitude = abs(duty)
    if magnitude <= deadzone_pwm:
        return 1
    if knee_command <= 0:
        return PWM_MAX - deadzone_pwm
    if magnitude <= knee_pwm:
        return knee_pwm - deadzone_pwm
    return PWM_MAX - knee_pwm


def command_limit_counts(pwm_limit: int, deadzone_pwm: int, knee_command: int = 0, knee_pwm: int = 0) -> int:
    """The largest whole command whose (knee) map stays within ``pwm_limit``: floor of the unmapped limit."""
    num = unmap_numerator(pwm_limit, deadzone_pwm, knee_command, knee_pwm)
    return num // unmap_denominator(pwm_limit, deadzone_pwm, knee_command, knee_pwm)
