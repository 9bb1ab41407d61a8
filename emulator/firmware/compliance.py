"""Compliance (stiffness) control, the outer loop of eq (41)-(42); the inner loop is the force PFC-O.

    e(k)   = target position - measured position            (mm)
    I(k)   = kI Ts e(k) + I(k-1)                            (eq 42, tau = Ts; N)
    r_F(k) = ks e(k) + I(k)                                 (eq 41; N, the inner force loop's setpoint)

With the integral term the static deflection under a payload m decays with time constant ks / kI
(docs/paper.md, Compliance); ks = 0 leaves a pure integrator.

Anti-windup (conditional integration with a clamped integrator): the step kI Ts e(k) is skipped when it would
push further into a saturation, i.e. when the force reference is already at its limit, or the inner loop's PWM
command was at its limit at the previous tick, in the direction of e; the integrator itself is kept within
+-integral_limit_n (the COMPLIANCE_I_LIMIT register), and r_F is clamped to +-reference_limit_n (FORCE_LIMIT:
the reference never asks for a force the force-limit supervision would trip on). The inner force PFC-O is
fed the clamped PWM (:mod:`emulator.firmware.pfc`), which is the anti-windup on the PWM.
"""

from __future__ import annotations


class ComplianceLaw:
    """Eq (41)-(42) with anti-windup; plain floats, no allocation per tick."""

    __slots__ = ("_ki_ts", "held", "integral_limit_n", "integral_n", "ks_n_per_mm", "reference_limit_n")

    def __init__(
        self,
        ks_n_per_mm: float,
        ki_per_s: float,
        ts_s: float,
        integral_limit_n: float,
        reference_limit_n: float,
    ) -> None:
        self.integral_n = 0.0
        self.held = False
        self.ks_n_per_mm = 0.0
        self._ki_ts = 0.0
        self.integral_limit_n = 0.0
        self.reference_limit_n = 0.0
        self.configure(ks_n_per_mm, ki_per_s, ts_s, integral_limit_n, reference_limit_n)

    def configure(
        self,
        ks_n_per_mm: float,
        ki_per_s: float,
        ts_s: float,
        integral_limit_n: float,
        reference_limit_n: float,
    ) -> None:
        """Set ks (N/mm), kI (N/(mm s)), Ts (s), the bounds on |I| and |r_F| (N, >= 0); the state is kept."""
        self.ks_n_per_mm = ks_n_per_mm
        self._ki_ts = ki_per_s * ts_s
        self.integral_limit_n = integral_limit_n
        self.reference_limit_n = reference_limit_n

    def clear(self) -> None:
        """The power-up state: I = 0, nothing held."""
        self.integral_n = 0.0
        self.held = False

    def reset(self, error_mm: float, measured_force_n: float) -> None:
        """Bumpless start: I = F_measured - ks e, so that the first r_F equals the measured force.

        I is kept within +-integral_limit_n (r_F then differs from a measured force beyond that bound).
        """
        integral = measured_force_n - self.ks_n_per_mm * error_mm
        limit = self.integral_limit_n
        self.integral_n = limit if integral > limit else -limit if integral < -limit else integral
        self.held = False

    def reference(self, error_mm: float, pwm_high: bool, pwm_low: bool) -> float:
        """r_F(k) in N for the position error e(k) in mm, updating I (eq 41-42, with anti-windup).

        ``pwm_high`` / ``pwm_low``: the inner loop's command was clamped at +limit / -limit at the previous
        tick (a positive error asks for more positive force, hence more positive PWM). Afterwards ``held``
        tells whether the anti-windup held the integrator this tick (STATUS INTEGRATOR_CLAMPED).
        """
        limit = self.reference_limit_n
        i_limit = self.integral_limit_n
        proportional = self.ks_n_per_mm * error_mm
        integral = self.integral_n
        candidate = integral + self._ki_ts * error_mm
        unclamped = proportional + candidate
        if error_mm > 0.0:
            blocked = pwm_high or unclamped > limit
        elif error_mm < 0.0:
            blocked = pwm_low or unclamped < -limit
        else:
            blocked = False
        if blocked:
            self.held = True
        elif candidate > i_limit:
            integral = self.integral_n = i_limit
            self.held = True
        elif candidate < -i_limit:
            integral = self.integral_n = -i_limit
            self.held = True
        else:
            integral = self.integral_n = candidate
            self.held = False
        reference = proportional + integral
        if reference > limit:
            return limit
        if reference < -limit:
            return -limit
        return reference
