"""Friction of the rod (seals, guide, encoder slider): one model shared by every integrator of the plant.

A friction model answers three questions, in newtons and metres per second:

- :attr:`FrictionModel.viscous_n_s_m`, the part linear in the velocity, c v. It is kept apart because the
  integrators treat it implicitly: a large c is stiff, and an explicit step would ring or diverge.
- :meth:`FrictionModel.sliding_n`, the magnitude of the rest of the friction while sliding at a speed
  |v| > 0 (Coulomb, Stribeck, ...), acting against the motion.
- :meth:`FrictionModel.sticks`, the stick/slip decision: a rod at rest stays at rest while the net applied
  force (pressures, gravity) is within the breakaway force.

The fixed-step integrator (:mod:`emulator.plant.physical`) projects the velocity onto 0 at a sign change
and holds it there while :meth:`~FrictionModel.sticks` says so; the ODE for general solvers
(:mod:`emulator.plant.ode`) uses :meth:`FrictionModel.force_n` with a Karnopp stick band. Both take the
model from :func:`make_friction`, so a model is written once.

Adding a model: subclass :class:`FrictionModel` in this file, give it a ``name`` and decorate it with
:func:`register`; select it with ``friction.model = "<name>"`` in the plant's parameter file. If it needs a
coefficient that :class:`FrictionParams` lacks, add the field there (with its unit and a default), and
nothing else changes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, TypeVar

from emulator.plant import validation as v
from emulator.plant.units import MM_PER_M

FRICTION_MODELS: dict[str, type[FrictionModel]] = {}
"""Friction models by name (``friction.model`` of the parameter file), filled by :func:`register`."""

M = TypeVar("M", bound="type[FrictionModel]")


def register(cls: M) -> M:
    """Class decorator: make a :class:`FrictionModel` subclass selectable by its ``name``."""
    FRICTION_MODELS[cls.name] = cls
    return cls


@dataclass(frozen=True)
class FrictionParams:
    """Coefficients of the friction models; ``model`` selects one of :data:`FRICTION_MODELS`.

    Stribeck (the default): sliding F_f = sign(v) (Fc + (Fs - Fc) exp(-(v / vs)^2)) + c v; stuck while the
    net applied force is at most Fs.
    """

    model: str = "stribeck"
    """Which model of :data:`FRICTION_MODELS` the plant runs."""
    static_n: float = 2.5
    """Fs, breakaway force of the seals (low-friction seals of a 16 mm bore: a few newtons)."""
    coulomb_n: float = 1.8
    """Fc, kinetic (Coulomb) friction."""
    stribeck_velocity_mm_s: float = 10.0
    """vs, Stribeck velocity: how fast the friction falls from Fs to Fc once the rod slides."""
    viscous_n_s_m: float = 90.0
    """c, viscous coefficient (seals, guide and the encoder slider); at most 150 N s/m (docs/plant.md). At
    the full-PWM speed it takes about 14 N of the 120 N: the speed comes from the exhaust flow."""

    def __post_init__(self) -> None:
        v.one_of("friction.model", self.model, list(FRICTION_MODELS))
        v.non_negative("friction.static_n", self.static_n)
        v.non_negative("friction.coulomb_n", self.coulomb_n)
        if self.coulomb_n > self.static_n:
            raise v.InvalidParameterError(
                "friction.coulomb_n", f"must be <= static_n {self.static_n}, got {self.coulomb_n}"
            )
        v.positive("friction.stribeck_velocity_mm_s", self.stribeck_velocity_mm_s)
        v.non_negative("friction.viscous_n_s_m", self.viscous_n_s_m)


class FrictionModel(ABC):
    """Friction on the rod as a function of its velocity and of the net force applied to it (see module)."""

    name: ClassVar[str]
    """The ``friction.model`` value that selects this model."""

    def __init__(self, params: FrictionParams) -> None:
        self.viscous_n_s_m = params.viscous_n_s_m
        """c of the linear part c v, N s/m (integrated implicitly)."""
        self.breakaway_n = params.static_n
        """A rod at rest stays stuck while |net applied force| <= this, N."""

    @abstractmethod
    def sliding_n(self, speed_m_s: float) -> float:
        """Magnitude (>= 0, N) of the non-viscous friction while sliding at ``speed_m_s`` = |v| > 0.

        Called once per integration substep of a moving rod: keep it cheap.
        """

    def sliding_function(self) -> Callable[[float], float]:
        """:meth:`sliding_n` as the fastest callable the integrator can hold in a local variable."""
        return self.sliding_n

    def sticks(self, net_force_n: float) -> bool:
        """Whether a rod at rest stays at rest under the net applied force ``net_force_n`` (N)."""
        return -self.breakaway_n <= net_force_n <= self.breakaway_n

    def force_n(self, velocity_m_s: float, net_force_n: float) -> float:
        """Friction force on the rod in N, positive along +x: against the motion while sliding; at rest the
        force that holds the rod (equal to the net applied force) while it sticks, else the breakaway force
        against the net force."""
        if velocity_m_s > 0.0:
            return -self.sliding_n(velocity_m_s) - self.viscous_n_s_m * velocity_m_s
        if velocity_m_s < 0.0:
            return self.sliding_n(-velocity_m_s) - self.viscous_n_s_m * velocity_m_s
        if self.sticks(net_force_n):
            return -net_force_n
        return -self.breakaway_n if net_force_n > 0.0 else self.breakaway_n


@register
class StribeckFriction(FrictionModel):
    """Coulomb + Stribeck + viscous with stiction: Fc + (Fs - Fc) exp(-(|v| / vs)^2) while sliding."""

    name = "stribeck"

    def __init__(self, params: FrictionParams) -> None:
        super().__init__(params)
        self.coulomb_n = params.coulomb_n
        self.stribeck_drop_n = params.static_n - params.coulomb_n
        self.inv_stribeck_m_s = MM_PER_M / params.stribeck_velocity_mm_s

    def sliding_n(self, speed_m_s: float) -> float:
        """Fc + (Fs - Fc) exp(-(|v| / vs)^2)."""
        q = speed_m_s * self.inv_stribeck_m_s
        return self.coulomb_n + self.stribeck_drop_n * math.exp(-q * q)

    def sliding_function(self) -> Callable[[float], float]:
        """A closure over the coefficients (no attribute look-ups on the integrator's hot path)."""
        fc, dfs, inv_vs, exp = self.coulomb_n, self.stribeck_drop_n, self.inv_stribeck_m_s, math.exp

        def sliding_n(speed_m_s: float) -> float:
            q = speed_m_s * inv_vs
            return fc + dfs * exp(-q * q)

        return sliding_n


def make_friction(params: FrictionParams) -> FrictionModel:
    """The friction model ``params.model`` built from ``params``."""
    v.one_of("friction.model", params.model, list(FRICTION_MODELS))
    return FRICTION_MODELS[params.model](params)
