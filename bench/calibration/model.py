"""The position model's speed per PWM count, which the knee rule matches the plant to.

Eq (6) is practically an integrator: a pole at 0.9987 and a velocity lag at 0.711 (docs/paper.md, ARX
models). In steady motion it moves the rod by B(1) / A'(1) mm per sample per count, A' being A with the pole
nearest z = 1 divided out (:func:`velocity_gain_per_sample`, the same as
:func:`bench.identify.arx.velocity_gain` without the identification's imports): 0.0061 mm per sample, i.e.
0.610 mm/s per count at Ts = 0.01 s, 110 mm/s for a command of 180. Any other position model (an identified
``model.json``, a campaign's ``[gains.position]``) is used the same way, provided it is near-integrating.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.calibration.errors import ModelError
from protocol.constants import TICK_PERIOD_S
from protocol.registers import by_name
from protocol.values import to_engineering

INTEGRATOR_TOLERANCE: float = 0.02
"""A near-integrating model has a real pole within this of z = 1 (eq 6: 0.9987)."""

EQ6_SOURCE = "eq (6)"


@dataclass(frozen=True)
class VelocityModel:
    """A position ARX model (A(z^-1) = 1 + a1 z^-1 + ..., B(z^-1) = b1 z^-1 + ...; eq 1) at sample time
    ``ts_s``, where it came from, its pole nearest z = 1 and its steady speed per PWM count."""

    a: tuple[float, ...]
    b: tuple[float, ...]
    ts_s: float
    source: str
    integrator_pole: float
    speed_gain_mm_s_per_pwm: float

    def speed_mm_s(self, command_pwm: float) -> float:
        """The model's steady speed for a constant command (mm/s)."""
        return self.speed_gain_mm_s_per_pwm * command_pwm


def velocity_gain_per_sample(a: Sequence[float], b: Sequence[float]) -> tuple[complex, float]:
    """(the pole p nearest z = 1, B(1) / A'(1)) with A(z^-1) = (1 - p z^-1) A'(z^-1) (module doc): the output
    change per sample per unit input in steady motion. The gain is only meaningful when p is real and near 1.
    """
    poles = np.roots(np.concatenate(([1.0], np.asarray(a, dtype=float))))
    k = int(np.argmin(np.abs(poles - 1.0)))
    rest = np.delete(poles, k)
    a_rest = np.real(np.poly(rest)) if rest.size else np.array([1.0])
    return complex(poles[k]), float(np.sum(b) / np.sum(a_rest))


def velocity_model(a: Sequence[float], b: Sequence[float], ts_s: float, source: str) -> VelocityModel:
    """Check a position model and compute its speed gain (module doc); ModelError naming ``source`` and
    what is wrong (empty or non-finite coefficients, a bad sample time, no real pole near z = 1, a gain
    that is not positive: +PWM extends the rod)."""
    coeff_a = tuple(float(v) for v in a)
    coeff_b = tuple(float(v) for v in b)
    if not coeff_a or not coeff_b:
        raise ModelError(f"{source}: the model needs coefficients a and b, got a={list(a)} b={list(b)}")
    if not all(math.isfinite(v) for v in coeff_a + coeff_b):
        raise ModelError(f"{source}: the coefficients must be finite numbers, got a={coeff_a} b={coeff_b}")
    if isinstance(ts_s, bool) or not isinstance(ts_s, int | float) or not math.isfinite(ts_s) or ts_s <= 0:
        raise ModelError(f"{source}: the sample time must be a positive number of seconds, got {ts_s!r}")
    nearest, per_sample = velocity_gain_per_sample(coeff_a, coeff_b)
    if abs(nearest.imag) > 1e-9 or abs(nearest.real - 1.0) > INTEGRATOR_TOLERANCE:
        raise ModelError(
            f"{source}: not a near-integrating position model (its pole nearest z = 1 is {nearest:.4g}; "
            f"eq (6)'s is 0.9987): the knee rule needs a model of position driven by PWM"
        )
    gain = per_sample / float(ts_s)
    if not math.isfinite(gain) or gain <= 0.0:
        raise ModelError(
            f"{source}: the model's speed gain is {gain:.4g} mm/s per count; +PWM extends the rod, so it "
            "must be positive"
        )
    return VelocityModel(coeff_a, coeff_b, float(ts_s), source, float(nearest.real), gain)


def eq6_model() -> VelocityModel:
    """Eq (6), the paper's position model: the POSITION gain bank's defaults in the register table
    (protocol/register_map.py, as :mod:`bench.identify.paper` reads them)."""

    def default(name: str) -> float:
        reg = by_name(name)
        return to_engineering(reg, reg.default)

    a = tuple(default(f"POSITION_A{i}") for i in (1, 2, 3))
    b = tuple(default(f"POSITION_C{i}") for i in (1, 2, 3))
    return velocity_model(a, b, TICK_PERIOD_S, EQ6_SOURCE)
