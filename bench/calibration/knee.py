"""The position-mode knee (u_k, p_k) from the measured speed characteristic and the model's speed gain.

The firmware's knee map (emulator/firmware/actuation.py, "Valve characteristic compensation") sends a
command u through the piecewise-linear inverse of the static characteristic: dz at u = 0+, p_k at u = u_k,
255 at u = 255. Its rule: p_k is the duty at which the open-loop speed equals the model's speed for the
command u_k (:mod:`bench.calibration.model`), so that, up to the knee, the loop sees about the speed the
model (eq 6) predicts. u_k is a design choice (180 by default, as in the paper campaign); p_k is read off
the measured curve by linear interpolation between the two duties whose speeds bracket the model's. The
speed at the dead zone is zero (the dead-zone probes found the valve closed there), which brackets a knee
below the first measured duty. When even the fastest duty measured is slower than the model at u_k, the
rule cannot be met: p_k is then 254 (the largest the firmware accepts: dz < p_k < 255) and ``reached`` is
False.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from bench.calibration.errors import CalibrationError
from protocol.constants import PWM_MAX

DEFAULT_KNEE_COMMAND: int = 180
"""u_k: the command at the knee (bench/campaigns/paper.toml); the measurement gives its duty p_k."""


@dataclass(frozen=True)
class Knee:
    """The knee: command u_k and duty p_k (the registers POSITION_KNEE_COMMAND / POSITION_KNEE_PWM), the
    model's speed at u_k that was matched, the unrounded duty, the duties that bracket it (the dead zone
    counts as a point of zero speed), and whether the curve reached the model's speed at all (if not, the
    exact duty and the bracket are None)."""

    command_pwm: int
    pwm: int
    target_speed_mm_s: float
    duty_pwm_exact: float | None
    bracket_pwm: tuple[int, int] | None
    reached: bool


def knee_from_speed_curve(
    curve: Sequence[tuple[int, float]],
    *,
    deadzone_pwm: int,
    speed_gain_mm_s_per_pwm: float,
    knee_command_pwm: int = DEFAULT_KNEE_COMMAND,
    threshold_pwm: int | None = None,
) -> Knee:
    """p_k for u_k by the knee rule (module doc). ``curve``: (duty, speed mm/s) with duties above the dead
    zone; ``threshold_pwm``: the PWM_DEADZONE written with it (default: the dead zone), which p_k must
    exceed (the firmware needs dz < p_k). CalibrationError without a single measured point; ValueError for
    u_k outside 1..254 or a non-positive gain."""
    if not 0 < knee_command_pwm < PWM_MAX:
        raise ValueError(f"knee_command_pwm must be 1..{PWM_MAX - 1}, got {knee_command_pwm}")
    if not speed_gain_mm_s_per_pwm > 0.0:
        raise ValueError(f"speed_gain_mm_s_per_pwm must be positive, got {speed_gain_mm_s_per_pwm}")
    points = sorted((int(d), float(s)) for d, s in curve if int(d) > deadzone_pwm)
    if not points:
        raise CalibrationError(
            "no duty above the dead zone gave a speed in both directions: the knee cannot be measured"
        )
    target = speed_gain_mm_s_per_pwm * knee_command_pwm
    lowest = max(deadzone_pwm, threshold_pwm if threshold_pwm is not None else deadzone_pwm) + 1
    highest = PWM_MAX - 1
    previous = (deadzone_pwm, 0.0)
    for duty, speed in points:
        if speed >= target:
            d0, s0 = previous
            exact = d0 + (target - s0) * (duty - d0) / (speed - s0) if speed > s0 else float(duty)
            pwm = min(highest, max(lowest, round(exact)))
            return Knee(knee_command_pwm, int(pwm), target, float(exact), (int(d0), duty), True)
        previous = (duty, speed)
    return Knee(knee_command_pwm, highest, target, None, None, False)
