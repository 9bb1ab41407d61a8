"""Independent closed-loop simulation of PFC-O on a linear ARX plant, in python-control.

This is the yardstick for the "simulation" column of Tables 1 and 2: the emulator's linear plant (eq 6/7)
driven by the emulated firmware must give the same step metrics as this simulation, which shares no code
with the emulator. Both are built from the same gain bank (read from the board's registers at the start of
the run) and the same conventions (docs/paper.md, "PFC law" and "Observer"):

- plant and model in the companion form of eq 35: A = [[-a1, -a2, -a3], [1, 0, 0], [0, 1, 0]],
  B = [1, 0, 0]^T, C = [b1, b2, b3], so y(k) = C x(k) and x(k+1) = A x(k) + B u(k);
- the paper's PFC-O: u(k) = Pc r(k) - Kc x_hat(k), observer eq 20
  x_hat(k+1) = A x_hat(k) + B u_sat(k) + K_ob (y(k) - C x_hat(k));
- the offset-free independent-model law: x_m(k+1) = A x_m(k) + B u_sat(k), d = y - C x_m,
  u(k) = Pc (r(k) - y(k)) - (Kc - Pc C) x_m(k), which equals (w(k+n) - C A^n x_m - d) / S;
- the control signal is rounded to whole PWM counts and clipped to +-``pwm_limit`` before it reaches the
  plant and the observer/model (u_sat), and the measured output is quantised like the sensor.

The step starts from an equilibrium (y0, u0) taken from the record (the loop held y0 with mean PWM u0 before
the step): the system is linear, so the simulation runs on deviations from it, with the saturation, PWM
rounding and quantisation applied to the absolute values.

The bank is decoded from the register snapshot by the host's one gain-bank codec
(:mod:`bench.design.registers`, re-exported here as :func:`bank_from_registers`), the law is
:class:`protocol.constants.ControlLaw` (or its name).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from bench.design.laws import parse_law
from bench.design.registers import GainBank, bank_from_registers, law_from_register
from protocol.constants import (
    FORCE_ADC_MAX,
    FORCE_ADC_MIN,
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    POSITION_COUNT_MM,
    ControlLaw,
)

INTEGRATING_A1: float = 1e-2
"""A model whose A(1) = 1 + a1 + a2 + a3 is smaller than this in magnitude is treated as integrating (eq 6
has A(1) = 0.0003): its rest output is not fixed by its input alone."""


def _law(law: ControlLaw | str) -> ControlLaw:
    """A law given as the register's enumeration or by its name (``paper``, ``offset_free``)."""
    return parse_law(law) if isinstance(law, str) else ControlLaw(law)


def _round_half_away(u: float) -> float:
    return math.copysign(math.floor(abs(u) + 0.5), u)


def closed_loop_system(
    bank: GainBank,
    law: ControlLaw | str,
    *,
    ts_s: float,
    y0: float,
    u0: float,
    pwm_limit: float,
    quantize: Callable[[float], float],
    round_pwm: Callable[[float], float] = _round_half_away,
) -> control.NonlinearIOSystem:
    """The discrete closed loop (plant + observer or internal model + law) as a python-control ``nlsys``.

    States: plant deviation x (3) then estimator deviation (3). Input: the reference deviation r - y0.
    Outputs: the measured output (absolute, quantised) and the applied PWM (absolute, rounded, clipped).
    """
    a_mat, b_vec, c_vec = bank.matrices()
    kc = np.array(bank.kc, dtype=float)
    kob = np.array(bank.kob, dtype=float)
    pc = float(bank.pc)
    paper = _law(law) is ControlLaw.PAPER

    def measured(x: NDArray[np.float64]) -> float:
        return quantize(y0 + float(c_vec @ x[:3]))

    def applied(x: NDArray[np.float64], dr: float) -> float:
        y = measured(x)
        xe = x[3:]
        du = pc * dr - float(kc @ xe) if paper else pc * (dr - (y - y0)) - float((kc - pc * c_vec) @ xe)
        u = round_pwm(u0 + du)
        return min(max(u, -pwm_limit), pwm_limit)

    def update(t: float, x: NDArray[np.float64], r: NDArray[np.float64], params: dict) -> NDArray[np.float64]:
        dr = float(np.atleast_1d(r)[0])
        du_sat = applied(x, dr) - u0
        xp = x[:3]
        xe = x[3:]
        xp_next = a_mat @ xp + b_vec * du_sat
        if paper:
            innov = (measured(x) - y0) - float(c_vec @ xe)
            xe_next = a_mat @ xe + b_vec * du_sat + kob * innov
        else:
            xe_next = a_mat @ xe + b_vec * du_sat
        return np.concatenate([xp_next, xe_next])

    def output(t: float, x: NDArray[np.float64], r: NDArray[np.float64], params: dict) -> NDArray[np.float64]:
        dr = float(np.atleast_1d(r)[0])
        return np.array([measured(x), applied(x, dr)])

    return control.nlsys(
        update, output, inputs=["dr"], outputs=["y", "u"], states=6, dt=ts_s, name="pfc_o_reference"
    )


@dataclass(frozen=True, slots=True)
class ReferenceResponse:
    """A simulated step: time from the step (s), measured output and applied PWM per sample."""

    time_s: NDArray[np.float64]
    output: NDArray[np.float64]
    pwm: NDArray[np.float64]


def simulate_step(
    bank: GainBank,
    law: ControlLaw | str,
    *,
    ts_s: float,
    initial: float,
    reference: float,
    duration_s: float,
    u0: float = 0.0,
    pwm_limit: float,
    quantize: Callable[[float], float],
    round_pwm: Callable[[float], float] = _round_half_away,
) -> ReferenceResponse:
    """Step of the reference from ``initial`` to ``reference`` at t = 0, from equilibrium, for ``duration_s``.

    Simulated with ``control.input_output_response`` on :func:`closed_loop_system`.
    """
    n = round(duration_s / ts_s) + 1
    t = np.arange(n) * ts_s
    sys = closed_loop_system(
        bank, law, ts_s=ts_s, y0=initial, u0=u0, pwm_limit=pwm_limit, quantize=quantize, round_pwm=round_pwm
    )
    dr = np.full(n, reference - initial)
    resp = control.input_output_response(sys, t, dr, np.zeros(6))
    return ReferenceResponse(time_s=t, output=np.asarray(resp.outputs[0]), pwm=np.asarray(resp.outputs[1]))


def quantize_position_mm(position_mm: float) -> float:
    """The encoder's reading of a position: whole counts of 0.01 mm (nearest)."""
    return math.floor(position_mm / POSITION_COUNT_MM + 0.5) * POSITION_COUNT_MM


def quantize_force_n(force_n: float) -> float:
    """The force as eq (40) reads it back: n_p = round((104.9074 - F) / 0.8437), clipped to 11 bits."""
    count = math.floor((FORCE_ADC_OFFSET_N - force_n) / FORCE_ADC_SLOPE_N + 0.5)
    count = min(max(count, FORCE_ADC_MIN), FORCE_ADC_MAX)
    return FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * count


def equilibrium_output(bank: GainBank, u0: float) -> float | None:
    """The model's output at rest under the constant PWM ``u0``: y = B(1) / A(1) u0 (eq 1 at z = 1).

    None for a (nearly) integrating model (|A(1)| below ``INTEGRATING_A1``, e.g. eq 6): its rest output
    also depends on where it started, which only the measurement tells.
    """
    a_at_1 = 1.0 + sum(bank.a)
    if abs(a_at_1) < INTEGRATING_A1:
        return None
    return sum(bank.b) / a_at_1 * u0


__all__ = [
    "INTEGRATING_A1",
    "GainBank",
    "ReferenceResponse",
    "bank_from_registers",
    "closed_loop_system",
    "equilibrium_output",
    "law_from_register",
    "quantize_force_n",
    "quantize_position_mm",
    "simulate_step",
]
