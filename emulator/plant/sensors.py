"""The plant's sensor path as the board sees it: encoder counts and the force ADC count of eq (40).

The wire and sensor facts (0.01 mm per encoder count, eq 40's offset and slope, the ADC's signed 11-bit
range) are the protocol's; this module only applies them. :class:`SensorParams` holds what differs
between benches (noise, the force path's lag); :class:`SensorPath` is what every plant shares.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from emulator.plant import validation as v
from protocol.constants import (
    FORCE_ADC_MAX,
    FORCE_ADC_MIN,
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    POSITION_COUNT_MM,
)

_COUNTS_PER_MM = 1.0 / POSITION_COUNT_MM


@dataclass(frozen=True)
class SensorParams:
    """Sensor noise, added in the plant's sensor path (0 = noiseless; seeded by ``make_plant(seed=)``)."""

    position_noise_counts: float = 0.0
    """Standard deviation of Gaussian encoder noise in counts (0.01 mm), rounded to whole counts."""
    force_noise_n: float = 0.0
    """Standard deviation of Gaussian noise on the sensed force in N, before ADC quantisation."""
    force_lag_s: float = 0.0
    """Time constant of the force sensor path (pressure transducer line and ADC filter), first order,
    sampled once per Ts; 0 = none. The truth ``force_n`` is not filtered."""

    def __post_init__(self) -> None:
        v.non_negative("sensors.position_noise_counts", self.position_noise_counts)
        v.non_negative("sensors.force_noise_n", self.force_noise_n)
        v.non_negative("sensors.force_lag_s", self.force_lag_s)


def count_to_force_n(count: int) -> float:
    """Force in N from the 11-bit ADC count n_p, eq (40): Y = 104.9074 - 0.8437 n_p."""
    return FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * count


def force_n_to_count(force_n: float) -> int:
    """ADC count n_p whose eq (40) reading is nearest to ``force_n``, clipped to -1024..1023.

    The inverse of :func:`count_to_force_n`, n_p = round((104.9074 - F) / 0.8437), quantised to
    0.8437 N and saturated at the signed 11-bit range (a NaN force is refused with ValueError).
    """
    if force_n != force_n:
        raise ValueError("force_n is NaN")
    raw = (FORCE_ADC_OFFSET_N - force_n) / FORCE_ADC_SLOPE_N
    if raw >= FORCE_ADC_MAX:
        return FORCE_ADC_MAX
    if raw <= FORCE_ADC_MIN:
        return FORCE_ADC_MIN
    return math.floor(raw + 0.5)


def position_mm_to_counts(position_mm: float) -> int:
    """Encoder reading in counts (0.01 mm each) of a rod position in mm, rounded to the nearest count."""
    return math.floor(position_mm * _COUNTS_PER_MM + 0.5)


def lag_coefficient(lag_s: float, ts_s: float) -> float:
    """Per-sample gain alpha of a first-order lag of time constant ``lag_s`` sampled every ``ts_s``:
    y(k+1) = y(k) + alpha (x(k+1) - y(k)), alpha = 1 - exp(-Ts / tau) (1 for no lag)."""
    return 1.0 if lag_s <= 0.0 else 1.0 - math.exp(-ts_s / lag_s)


class SensorPath:
    """What the board's sensors make of a plant's true outputs, once per sample: the encoder quantised to
    0.01 mm, the force through a first-order lag (the transducer on its line and the ADC filter, see
    :func:`lag_coefficient`) and then the eq (40) ADC count, each with optional seeded Gaussian noise
    (position noise drawn before force noise, so a seed gives one sequence).

    A path made with ``seed=None`` draws its seed once, so that :meth:`reset` still replays it exactly.
    """

    __slots__ = (
        "_alpha",
        "_force_noise_n",
        "_position_noise",
        "_rng",
        "force_count",
        "position_counts",
        "seed",
        "sensed_n",
    )

    def __init__(self, params: SensorParams, ts_s: float, seed: int | None, force_n: float = 0.0) -> None:
        self.seed = seed if seed is not None else random.SystemRandom().getrandbits(64)
        """The noise generator's seed (drawn once when none was given)."""
        self._position_noise = params.position_noise_counts
        self._force_noise_n = params.force_noise_n
        self._alpha = lag_coefficient(params.force_lag_s, ts_s)
        self._rng = random.Random(self.seed)
        self.sensed_n = force_n
        """The lagged force in N, before noise and quantisation."""
        self.position_counts = 0
        self.force_count = 0

    def reset(self, force_n: float = 0.0) -> None:
        """Back to the state of construction: noise generator re-seeded, the lag resting at ``force_n``."""
        self._rng = random.Random(self.seed)
        self.sensed_n = force_n
        self.position_counts = 0
        self.force_count = 0

    def settle(self, position_mm: float, force_n: float) -> None:
        """Read the sensors at rest at these true outputs: the lag settled there, no noise drawn (a model
        restarted at rest reads its new state at once; the noise sequence goes on with the next sample)."""
        self.sensed_n = force_n
        self.position_counts = position_mm_to_counts(position_mm)
        self.force_count = force_n_to_count(force_n)

    def sample(self, position_mm: float, force_n: float) -> None:
        """Read the sensors at the true rod position (mm) and force (N) of this sample."""
        counts = position_mm_to_counts(position_mm)
        self.sensed_n += self._alpha * (force_n - self.sensed_n)
        force = self.sensed_n
        if self._position_noise > 0.0:
            counts += round(self._rng.gauss(0.0, self._position_noise))
        if self._force_noise_n > 0.0:
            force += self._rng.gauss(0.0, self._force_noise_n)
        self.position_counts = counts
        self.force_count = force_n_to_count(force)
