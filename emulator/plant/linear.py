"""The paper's identified linear plant: eq (6) for position and eq (7) for force, on the same PWM.

Both models are ARX with delay 1 (eq 1): y(k) = -a1 y(k-1) - a2 y(k-2) - a3 y(k-3)
+ b1 u(k-1) + b2 u(k-2) + b3 u(k-3). The position model runs on the deviation from the initial
position (default 100 mm), the force model from zero force; both start at rest (zero history). After
``step(u_k)`` the outputs are y(k+1), exactly what ``control.forced_response`` gives for the same input.

The linear plant has no stroke, no stops and no supply: its position is not limited to the stroke. The
payload and the supply pressure have no effect on it (the calls are accepted and validated). Clamping
freezes the position output where it is; on release the position model restarts at rest from there.
The force model always runs (eq 7 was identified with the rod held).

On a change of the board's control mode both models restart at rest where their outputs are
(:meth:`LinearPlant.control_mode_changed`, called by the bus): the paper's simulations run each experiment's
loop from rest, whereas here one PWM drives both models, so a position hold before a compliance experiment
would leave eq 7 at the -17 N its PWM history says and start the compliance loop from there
(docs/plant.md, "The linear plant").
"""

from __future__ import annotations

import math

from emulator.plant.base import MOUNTING_NAMES, PlantBase
from emulator.plant.flow import ATMOSPHERE_PA
from emulator.plant.params import LinearParams
from emulator.plant.validation import InvalidParameterError
from protocol.constants import PWM_MAX


class LinearPlant(PlantBase):
    """Eq (6) and (7) behind the :class:`~emulator.plant.base.Plant` interface (plain float arithmetic)."""

    __slots__ = (
        "_a",
        "_b",
        "_clamped",
        "_f1",
        "_f2",
        "_f3",
        "_fa",
        "_fb",
        "_fu1",
        "_fu2",
        "_u1",
        "_u2",
        "_velocity_mm_s",
        "_y0",
        "_y1",
        "_y2",
        "_y3",
        "params",
        "payload_kg",
        "supply_pa",
    )

    def __init__(self, params: LinearParams | None = None, seed: int | None = None) -> None:
        self.params = params if params is not None else LinearParams()
        self._a, self._b = self.params.position.padded()
        self._fa, self._fb = self.params.force.padded()
        super().__init__(self.params.sensors, self.params.ts_s, seed, MOUNTING_NAMES[self.params.mounting])

    def _reset_state(self) -> None:
        """At rest where the parameters start it: zero histories, no payload, rod free."""
        self.payload_kg = 0.0
        self.supply_pa = math.nan
        self._clamped = False
        self._y0 = self.params.initial_position_mm
        # deviation histories y(k), y(k-1), y(k-2) and inputs u(k-1), u(k-2): at rest
        self._y1 = self._y2 = self._y3 = 0.0
        self._u1 = self._u2 = 0.0
        self._f1 = self._f2 = self._f3 = 0.0
        self._fu1 = self._fu2 = 0.0
        self._velocity_mm_s = 0.0

    # -- the board's side -------------------------------------------------------------------------
    def step(self, pwm: int) -> None:
        """Hold ``pwm`` (clipped to -255..255) for one sample and advance eq (6) and eq (7) by one step."""
        u = float(pwm)
        if not u == u:  # NaN
            raise ValueError("pwm is NaN")
        if u > PWM_MAX:
            u = float(PWM_MAX)
        elif u < -PWM_MAX:
            u = float(-PWM_MAX)
        if self._clamped:
            self._velocity_mm_s = 0.0
        else:
            a1, a2, a3 = self._a
            b1, b2, b3 = self._b
            y1 = self._y1
            y = -a1 * y1 - a2 * self._y2 - a3 * self._y3 + b1 * u + b2 * self._u1 + b3 * self._u2
            self._y3 = self._y2
            self._y2 = y1
            self._y1 = y
            self._u2 = self._u1
            self._u1 = u
            self._velocity_mm_s = (y - y1) / self.ts_s
        fa1, fa2, fa3 = self._fa
        fb1, fb2, fb3 = self._fb
        f1 = self._f1
        f = -fa1 * f1 - fa2 * self._f2 - fa3 * self._f3 + fb1 * u + fb2 * self._fu1 + fb3 * self._fu2
        self._f3 = self._f2
        self._f2 = f1
        self._f1 = f
        self._fu2 = self._fu1
        self._fu1 = u
        self._sample_sensors()

    def control_mode_changed(self) -> None:
        """Both models at rest where they are: the position model re-based on its output, the force model
        restarted from zero force (eq 7 describes the force the valves build from rest)."""
        self._y0 += self._y1
        self._y1 = self._y2 = self._y3 = 0.0
        self._u1 = self._u2 = 0.0
        self._velocity_mm_s = 0.0
        self._f1 = self._f2 = self._f3 = 0.0
        self._fu1 = self._fu2 = 0.0
        self._sensors.settle(self.position_mm, self.force_n)

    # -- fixture --------------------------------------------------------------------------------------
    def set_payload_kg(self, mass_kg: float) -> None:
        """Accepted and validated; the linear plant's eq (6) has no mass, so it has no effect."""
        if not math.isfinite(mass_kg) or mass_kg < 0.0:
            raise InvalidParameterError("payload_kg", f"must be finite and >= 0, got {mass_kg!r}")
        self.payload_kg = float(mass_kg)

    def set_clamped(self, clamped: bool) -> None:
        """Freeze the position output where it is (True) or release it to restart at rest there (False)."""
        clamped = bool(clamped)
        if clamped == self._clamped:
            return
        # re-base the position model on the current output, at rest: a held rod has no velocity
        self._y0 += self._y1
        self._y1 = self._y2 = self._y3 = 0.0
        self._u1 = self._u2 = 0.0
        self._velocity_mm_s = 0.0
        self._clamped = clamped

    def set_supply_pa(self, supply_pa: float) -> None:
        """Accepted and validated (must exceed atmosphere); eq (6) and (7) have no supply pressure."""
        if not math.isfinite(supply_pa) or supply_pa <= ATMOSPHERE_PA:
            raise InvalidParameterError(
                "supply_pa", f"must be finite and > {ATMOSPHERE_PA} Pa, got {supply_pa!r}"
            )
        self.supply_pa = float(supply_pa)

    # -- truth ----------------------------------------------------------------------------------------
    @property
    def clamped(self) -> bool:
        """Whether the fixture holds the rod."""
        return self._clamped

    @property
    def position_mm(self) -> float:
        """Eq (6) output in mm (initial position plus the model's deviation)."""
        return self._y0 + self._y1

    @property
    def velocity_mm_s(self) -> float:
        """Backward difference of the eq (6) output over the last sample, mm/s (0 when clamped)."""
        return self._velocity_mm_s

    @property
    def force_n(self) -> float:
        """Eq (7) output in N."""
        return self._f1
