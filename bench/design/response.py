"""Linear closed-loop step response of a PFC-O design on its own model (for checks and reports).

The plant is the model itself (eq 8), the estimator is the observer of eq (20) or the independent model,
the law is eq (19) or its offset-free form (see :mod:`bench.design.pfc`). Everything starts at rest
(x = x_hat = x_m = 0, y = 0) and r jumps to ``step`` at k = 0. With a PWM limit the controller output is
clipped and the estimator is fed the clipped value, as the firmware does (docs/paper.md, Observer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.design.pfc import PfcGains
from bench.design.statespace import StateSpace
from protocol.constants import ControlLaw

DESIGN_RESPONSE_S: float = 3.0
"""Length of the linear closed-loop step response shown with a design."""


@dataclass(frozen=True)
class StepResponse:
    """Samples k = 0..n-1 of the output y (model unit) and the applied input u (PWM) after a step."""

    ts_s: float
    step: float
    y: np.ndarray
    u: np.ndarray

    @property
    def time_s(self) -> np.ndarray:
        """k Ts for every sample."""
        return np.arange(self.y.size) * self.ts_s


def first_move(gains: PfcGains, step: float) -> float:
    """PWM at the step instant from rest: u(0) = Pc * step for both laws (y and the states are still 0)."""
    return gains.pc * float(step)


def step_response(
    model: StateSpace,
    gains: PfcGains,
    k_ob: np.ndarray,
    law: ControlLaw,
    *,
    step: float,
    n_samples: int,
    ts_s: float,
    pwm_limit: float | None = None,
) -> StepResponse:
    """Simulate n_samples of the closed loop after a reference step of ``step`` (model unit) from rest."""
    if n_samples < 1:
        raise ValueError(f"n_samples = {n_samples}: need at least one sample")
    a, b, c = model.a, model.b[:, 0], model.c[0, :]
    kc = np.asarray(gains.kc, dtype=float)
    km = gains.independent_model_gain(model.c)[0, :]
    k = np.asarray(k_ob, dtype=float).reshape(-1)
    x = np.zeros(model.order)
    est = np.zeros(model.order)
    y_out = np.empty(n_samples)
    u_out = np.empty(n_samples)
    for i in range(n_samples):
        y = float(c @ x)
        if law is ControlLaw.PAPER:
            u = gains.pc * step - float(kc @ est)
        else:
            u = gains.pc * (step - y) - float(km @ est)
        if pwm_limit is not None:
            u = min(max(u, -pwm_limit), pwm_limit)
        y_out[i], u_out[i] = y, u
        injection = k * (y - float(c @ est)) if law is ControlLaw.PAPER else 0.0  # eq (20); none for x_m
        est = a @ est + b * u + injection
        x = a @ x + b * u
    return StepResponse(ts_s=ts_s, step=float(step), y=y_out, u=u_out)
