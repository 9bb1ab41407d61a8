"""One checked PFC-O design from a model: gains (eq 19), observer (eq 20, 33), verdict (eq 22-23), first move.

A design is refused, with every reason stated, when its closed loop is not stable or when its first move
(the PWM at the instant of a reference step of a stated size from rest, Pc * step) exceeds the PWM limit by
more than a stated factor.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.design.observer import observer_gain
from bench.design.pfc import PfcGains, pfc_gains
from bench.design.response import first_move
from bench.design.stability import StabilityVerdict, assess_stability
from bench.design.statespace import StateSpace
from protocol.constants import ControlLaw

DESIGN_FIRST_MOVE_FACTOR: float = 4.0
"""A design is refused when its first move exceeds the PWM limit by more than this factor."""

DESIGN_REFERENCE_STEP: dict[str, float] = {"position": 10.0, "force": 20.0, "compliance": 20.0}
"""Reference step (mm for position, N for force and compliance) of the first-move check, per bank: the
paper's position design moves 234 PWM for 10 mm (docs/paper.md: a step small enough not to saturate)."""


class DesignParameterError(ValueError):
    """A design parameter is invalid; ``parameter`` names its group: ``horizon`` (psi, n: eq 15-19),
    ``observer_poles`` (eq 33) or ``first_move`` (the check's step, PWM limit and factor)."""

    def __init__(self, parameter: str, message: str) -> None:
        self.parameter = parameter
        super().__init__(message)


class DesignRefused(ValueError):
    """The design is valid arithmetic but must not go to a board; ``reasons`` says why (each one line)."""

    def __init__(self, reasons: Sequence[str]) -> None:
        self.reasons = tuple(reasons)
        super().__init__("design refused: " + "; ".join(self.reasons))


@dataclass(frozen=True)
class FirstMoveCheck:
    """u(0) = Pc * step (PWM) for a reference step of ``step`` (model unit) from rest, against the limit."""

    step: float
    pwm: float
    pwm_limit: float
    max_factor: float

    @property
    def factor(self) -> float:
        """|u(0)| / PWM limit."""
        return abs(self.pwm) / self.pwm_limit

    @property
    def ok(self) -> bool:
        """True when |u(0)| <= max_factor * PWM limit."""
        return self.factor <= self.max_factor


@dataclass(frozen=True)
class Design:
    """A PFC-O design that passed its checks."""

    model: StateSpace
    ts_s: float
    gains: PfcGains
    observer_poles: tuple[complex, ...]
    k_ob: tuple[float, ...]
    law: ControlLaw
    verdict: StabilityVerdict
    first_move: FirstMoveCheck

    def k_ob_array(self) -> np.ndarray:
        """K_ob as an (N,) array."""
        return np.asarray(self.k_ob, dtype=float)


def check_first_move(gains: PfcGains, step: float, pwm_limit: float, max_factor: float) -> FirstMoveCheck:
    """Compute u(0) = Pc * step and compare it with max_factor * pwm_limit."""
    if not (np.isfinite(step) and step != 0.0):
        raise ValueError(f"reference step = {step!r}: the first-move check needs a finite non-zero step")
    if not (np.isfinite(pwm_limit) and pwm_limit > 0.0):
        raise ValueError(f"PWM limit = {pwm_limit!r}: must be positive")
    if not (np.isfinite(max_factor) and max_factor > 0.0):
        raise ValueError(f"first-move factor = {max_factor!r}: must be positive")
    return FirstMoveCheck(
        step=float(step),
        pwm=first_move(gains, step),
        pwm_limit=float(pwm_limit),
        max_factor=float(max_factor),
    )


def design_pfc_o(
    model: StateSpace,
    *,
    ts_s: float,
    psi: float,
    n: int,
    observer_poles: Sequence[complex],
    law: ControlLaw,
    reference_step: float,
    pwm_limit: float,
    max_first_move_factor: float,
    unit: str = "",
) -> Design:
    """Design PFC-O for ``model``: gains, observer gain, eq (22)/(23) verdict, first-move check.

    Raises :class:`DesignParameterError` (a ValueError) for invalid parameters (psi, n, poles, step, limits)
    and :class:`DesignRefused` listing every reason when the loop is not stable or the first move is too
    large.
    """
    try:
        gains = pfc_gains(model, psi, n)
    except ValueError as exc:
        raise DesignParameterError("horizon", str(exc)) from None
    try:
        k_ob = observer_gain(model, observer_poles)
    except ValueError as exc:
        raise DesignParameterError("observer_poles", str(exc)) from None
    verdict = assess_stability(model, gains, k_ob, law)
    try:
        move = check_first_move(gains, reference_step, pwm_limit, max_first_move_factor)
    except ValueError as exc:
        raise DesignParameterError("first_move", str(exc)) from None
    reasons = list(verdict.reasons)
    if not move.ok:
        reasons.append(
            f"first move {move.pwm:.1f} PWM for a reference step of {move.step:g} {unit}".rstrip()
            + f" from rest is {move.factor:.2f} x the PWM limit {move.pwm_limit:g}, above the allowed "
            f"{move.max_factor:g} x (Pc = {gains.pc:.6g} PWM per unit: choose psi closer to 1 or a larger n)"
        )
    if reasons:
        raise DesignRefused(reasons)
    return Design(
        model=model,
        ts_s=float(ts_s),
        gains=gains,
        observer_poles=tuple(complex(p) for p in observer_poles),
        k_ob=tuple(float(v) for v in k_ob),
        law=law,
        verdict=verdict,
        first_move=move,
    )
