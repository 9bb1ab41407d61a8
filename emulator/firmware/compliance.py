"""Compliance (stiffness) control, the outer loop of eq (41)-(42); the inner loop is the force PFC-O.

    e(k)   = target position - measured position            (encoder counts)
    I(k)   = kI Ts e(k) + I(k-1)                            (eq 42, tau = Ts)
    r_F(k) = ks e(k) + I(k)                                 (eq 41, the inner force loop's setpoint)

With the integral term the static deflection under a payload m decays with time constant ks / kI
(docs/paper.md, Compliance); ks = 0 leaves a pure integrator.

Exact integers, as an 8-bit firmware computes it and as the C firmware does (``pn_compliance.c``): with the
register scales every term is a whole number of 1e-7 N (``protocol.firmware``): ks e = KS_raw e x 100,
kI Ts e = KI_raw e, the start value F_measured = (1049074 - 8437 n_p) x 1000 by eq (40), the bounds raw
centinewtons x 100000. Nothing is rounded until the reference leaves the law (the PFC gets r_F / 1e7 N,
telemetry r_F in 0.01 N rounded half away from zero), so both firmwares take every decision at an exact
edge the same way.

Anti-windup (conditional integration with a clamped integrator): the step kI Ts e(k) is skipped when it would
push further into a saturation, i.e. when the force reference is already at its limit, or the inner loop's PWM
command was at its limit at the previous tick, in the direction of e; the integrator itself is kept within
+-integral limit (the COMPLIANCE_I_LIMIT register), and r_F is clamped to +-reference limit (FORCE_LIMIT:
the reference never asks for a force the force-limit supervision would trip on). The inner force PFC-O is
fed the clamped PWM (:mod:`emulator.firmware.pfc`), which is the anti-windup on the PWM.
"""

from __future__ import annotations

from typing import Final

from protocol.firmware import N7_PER_FORCE_E4, N7_PER_FORCE_UNIT, N7_PER_KI_ERROR, N7_PER_KS_ERROR, force_e4

N7_PER_N: Final = 10_000_000
"""The law's unit, 1e-7 N, per newton."""


class ComplianceLaw:
    """Eq (41)-(42) with anti-windup in integers of 1e-7 N; no allocation per tick."""

    __slots__ = ("held", "integral", "integral_limit", "ki_raw", "ks_raw", "reference_limit")

    def __init__(self, ks_raw: int, ki_raw: int, integral_limit_raw: int, reference_limit_raw: int) -> None:
        self.integral = 0
        self.held = False
        self.ks_raw = self.ki_raw = self.integral_limit = self.reference_limit = 0
        self.configure(ks_raw, ki_raw, integral_limit_raw, reference_limit_raw)

    def configure(self, ks_raw: int, ki_raw: int, integral_limit_raw: int, reference_limit_raw: int) -> None:
        """Set KS and KI (raw register counts) and the bounds on |I| and |r_F| (raw 0.01 N, >= 0); the state
        is kept."""
        self.ks_raw = ks_raw
        self.ki_raw = ki_raw
        self.integral_limit = integral_limit_raw * N7_PER_FORCE_UNIT
        self.reference_limit = reference_limit_raw * N7_PER_FORCE_UNIT

    @property
    def integral_n(self) -> float:
        """The integrator I in N (for logs and tests; the law itself stays in 1e-7 N)."""
        return self.integral / N7_PER_N

    def clear(self) -> None:
        """The power-up state: I = 0, nothing held."""
        self.integral = 0
        self.held = False

    def reset(self, error_counts: int, adc: int) -> None:
        """Bumpless start: I = F_measured - ks e (F by eq 40 from the ADC count), so that the first r_F equals
        the measured force. I is kept within the integral bound."""
        integral = force_e4(adc) * N7_PER_FORCE_E4 - self.ks_raw * error_counts * N7_PER_KS_ERROR
        limit = self.integral_limit
        self.integral = limit if integral > limit else -limit if integral < -limit else integral
        self.held = False

    def reference(self, error_counts: int, pwm_high: bool, pwm_low: bool) -> int:
        """r_F(k) in 1e-7 N for the position error e(k) in encoder counts, updating I (eq 41-42, anti-windup).

        ``pwm_high`` / ``pwm_low``: the inner loop's command was clamped at +limit / -limit at the previous
        tick (a positive error asks for more positive force, hence more positive PWM). Afterwards ``held``
        tells whether the anti-windup held the integrator this tick (STATUS INTEGRATOR_CLAMPED).
        """
        limit = self.reference_limit
        i_limit = self.integral_limit
        proportional = self.ks_raw * error_counts * N7_PER_KS_ERROR
        candidate = self.integral + self.ki_raw * error_counts * N7_PER_KI_ERROR
        unclamped = proportional + candidate
        if error_counts > 0:
            blocked = pwm_high or unclamped > limit
        elif error_counts < 0:
            blocked = pwm_low or unclamped < -limit
        else:
            blocked = False
        if blocked:
            self.held = True
        elif candidate > i_limit:
            self.integral = i_limit
            self.held = True
        elif candidate < -i_limit:
            self.integral = -i_limit
            self.held = True
        else:
            self.integral = candidate
            self.held = False
        reference = proportional + self.integral
        if reference > limit:
            return limit
        if reference < -limit:
            return -limit
        return reference
