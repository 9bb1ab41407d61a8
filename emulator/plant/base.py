"""The interface every plant offers the firmware (apply PWM for one sample, read the sensors).

Sign conventions: position increases as the rod extends; +PWM pulses valve 1 (chamber 1: the rod
extends and the force is positive), -PWM pulses valve 2. The sensors are what the board sees (encoder
counts of 0.01 mm, the force ADC count n_p of eq 40); the ``*_mm``, ``*_mm_s`` and ``*_n`` properties
are the truth, for tests and reports. Fixture calls (payload, clamp, supply, reset) take effect from the
next ``step``.

:class:`Plant` is the interface (a protocol: what the firmware and the fixture may call);
:class:`PlantBase` is the shared implementation of its sensor side, the mounting and ``reset``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Literal, Protocol, runtime_checkable

from emulator.plant.sensors import SensorParams, SensorPath
from protocol.constants import Mounting

PlantKind = Literal["nonlinear", "linear"]
"""The two plants of :func:`emulator.plant.make_plant`."""


_GRAVITY_DIRECTION = {
    Mounting.HORIZONTAL: 0.0,
    Mounting.VERTICAL_ROD_DOWN: 1.0,
    Mounting.VERTICAL_ROD_UP: -1.0,
}


def gravity_direction(mounting: Mounting) -> float:
    """Component of gravity along +x (extension) for ``mounting``: 0, +1 or -1."""
    return _GRAVITY_DIRECTION[mounting]


MOUNTING_NAMES: dict[str, Mounting] = {
    "horizontal": Mounting.HORIZONTAL,
    "vertical": Mounting.VERTICAL_ROD_DOWN,
    "vertical_rod_up": Mounting.VERTICAL_ROD_UP,
}
"""The parameter files' mounting names: 'vertical' is the paper's (rod down, the mass hangs from it)."""


@runtime_checkable
class Plant(Protocol):
    """One actuator as the board's firmware drives and senses it, one sample Ts at a time."""

    ts_s: float
    """Sample time in s (0.01 s): how long one :meth:`step` holds its PWM."""

    def step(self, pwm: int) -> None:
        """Hold the duty ``pwm`` (-255..255, clipped) for one sample Ts and advance the plant."""
        ...

    @property
    def position_counts(self) -> int:
        """Encoder reading, 0.01 mm per count (quantised, plus sensor noise if configured)."""
        ...

    @property
    def force_count(self) -> int:
        """Force ADC count n_p of eq (40), signed 11-bit -1024..1023 (clipped): F = 104.9074 - 0.8437 n_p."""
        ...

    @property
    def mounting(self) -> Mounting:
        """How the cylinder is mounted (the direction of gravity along the rod)."""
        ...

    def reset(self) -> None:
        """Return to exactly the state of construction (noise generator re-seeded): a reset plant replays
        the same input bit for bit as a new one."""
        ...

    def control_mode_changed(self) -> None:
        """The board driving this plant entered another control mode (the bus tells it). Physics does
        not care; a model of a simulation that runs each experiment from rest may restart there."""
        ...

    def set_payload_kg(self, mass_kg: float) -> None:
        """Attach (mass > 0) or remove (0) a payload on the rod, effective from the next step."""
        ...

    def set_clamped(self, clamped: bool) -> None:
        """Clamp the rod where it is now (True) or release it (False), effective from the next step."""
        ...

    def set_supply_pa(self, supply_pa: float) -> None:
        """Set the absolute supply pressure in Pa, effective from the next step."""
        ...

    @property
    def position_mm(self) -> float:
        """True rod position in mm (0 = fully retracted)."""
        ...

    @property
    def velocity_mm_s(self) -> float:
        """True rod velocity in mm/s (positive extending)."""
        ...

    @property
    def force_n(self) -> float:
        """True rod force in N (positive pushing outwards)."""
        ...


class PlantBase(ABC):
    """What every plant shares: the sensor path (encoder, force ADC by eq 40, quantisation, noise), the
    mounting, and :meth:`reset`. A subclass sets its state in :meth:`_reset_state` (called by the
    constructor and by :meth:`reset`); :meth:`_sample_sensors` reads its true outputs into the sensors.
    """

    __slots__ = ("_mounting", "_sensors", "ts_s")

    def __init__(self, sensors: SensorParams, ts_s: float, seed: int | None, mounting: Mounting) -> None:
        self.ts_s = ts_s
        self._mounting = mounting
        self._sensors = SensorPath(sensors, ts_s, seed)
        self._reset_state()
        self._sensors.reset(self.force_n)
        self._sample_sensors()

    @abstractmethod
    def _reset_state(self) -> None:
        """Set every state variable (and the fixture's settings) to its construction-time value."""

    def reset(self) -> None:
        """Return to exactly the state of construction, the sensor noise re-seeded (see :class:`Plant`)."""
        self._reset_state()
        self._sensors.reset(self.force_n)
        self._sample_sensors()

    def control_mode_changed(self) -> None:  # noqa: B027 - a no-op default that plants may override
        """Nothing: a physical plant carries its state through a change of control mode."""

    def _sample_sensors(self) -> None:
        """Read the sensors once per sample at the true outputs (quantised, with the seeded noise)."""
        self._sensors.sample(self.position_mm, self.force_n)

    @property
    def position_counts(self) -> int:
        """Encoder reading, 0.01 mm per count."""
        return self._sensors.position_counts

    @property
    def force_count(self) -> int:
        """Force ADC count n_p of eq (40) of the sensed force."""
        return self._sensors.force_count

    @property
    def mounting(self) -> Mounting:
        """How the cylinder is mounted."""
        return self._mounting

    @property
    @abstractmethod
    def position_mm(self) -> float:
        """True rod position in mm."""

    @property
    @abstractmethod
    def force_n(self) -> float:
        """True rod force in N."""
