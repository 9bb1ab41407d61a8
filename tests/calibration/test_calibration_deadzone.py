"""The dead zone from probes (bench.calibration.deadzone) on synthetic records: what counts as an opened
valve, the search that chooses the duties, and the boundary read off the probes."""

from __future__ import annotations

import numpy as np
import pytest

from bench.calibration import (
    CalibrationError,
    DeadZoneSearch,
    ProbeResult,
    deadzone_from_probes,
    probe_result,
)
from bench.calibration.deadzone import OPENING_FORCE_N, OPENING_MOTION_MM
from protocol.constants import FORCE_ADC_SLOPE_N

TS = 0.01


def _quantised(force_n: np.ndarray) -> np.ndarray:
    """The force as the ADC reports it: whole counts of 0.8437 N (eq 40)."""
    return np.round(force_n / FORCE_ADC_SLOPE_N) * FORCE_ADC_SLOPE_N


def _probe(force_n: np.ndarray, position_mm: np.ndarray | None = None, direction: int = 1) -> ProbeResult:
    t = np.arange(force_n.size) * TS
    x = np.full(force_n.size, 100.0) if position_mm is None else position_mm
    return probe_result(direction, 50, t, x, force_n, rest_force_n=0.0, rest_position_mm=100.0)


def test_a_force_step_of_two_counts_in_the_probes_direction_is_an_opened_valve() -> None:
    rising = _quantised(np.linspace(0.0, 3.0, 50))
    assert _probe(rising).opened
    assert not _probe(-rising).opened  # the other way is not this valve filling its chamber
    assert _probe(-rising, direction=-1).opened


def test_one_count_of_flicker_is_not_an_opening() -> None:
    flicker = np.where(np.arange(50) % 2 == 0, 0.0, FORCE_ADC_SLOPE_N)
    result = _probe(flicker)
    assert not result.opened
    assert result.force_change_n < OPENING_FORCE_N


def test_a_lasting_rise_of_one_count_is_an_opened_valve() -> None:
    # a valve that barely opens: its 3/2 valve exhausts the chamber between pulses, the pressure settles
    # one count above rest
    lasting = _quantised(np.concatenate([np.zeros(10), np.full(40, 1.0)]))
    result = _probe(lasting)
    assert result.opened and result.force_change_n < OPENING_FORCE_N
    assert not _probe(lasting[:15]).opened  # too short to tell from flicker


def test_noise_is_averaged_before_the_threshold() -> None:
    rng = np.random.default_rng(18)
    noisy = _quantised(rng.normal(0.0, 0.5, 50))
    assert np.max(noisy) >= 2 * FORCE_ADC_SLOPE_N - 1e-9  # single readings reach the threshold
    assert not _probe(noisy).opened


def test_rod_motion_in_the_probes_direction_also_shows_an_opening() -> None:
    force = np.zeros(50)
    moving = 100.0 + np.linspace(0.0, 0.5, 50)
    assert _probe(force, moving).opened
    assert _probe(force, moving).motion_mm > OPENING_MOTION_MM
    assert not _probe(force, 200.0 - moving).opened
    rng = np.random.default_rng(3)
    encoder_noise = 100.0 + np.round(rng.normal(0.0, 2.0, 50)) * 0.01  # 2 counts of noise
    assert not _probe(force, encoder_noise).opened


def test_a_probe_without_samples_is_an_error() -> None:
    with pytest.raises(CalibrationError, match="no samples"):
        _probe(np.array([]), np.array([]))


def _search(threshold: float, **kwargs: object) -> tuple[list[int], list[ProbeResult]]:
    """Run the search against a valve that opens above ``threshold`` (a pulse longer than its delay)."""
    search = DeadZoneSearch(**kwargs)  # type: ignore[arg-type]
    duties: list[int] = []
    probes: list[ProbeResult] = []
    while (duty := search.next_duty()) is not None:
        opened = duty > threshold
        duties.append(duty)
        probes.append(ProbeResult(1, duty, opened, 2.0 if opened else 0.0, 0.0, 0.5))
        search.record(duty, opened)
        assert len(duties) < 30
    return duties, probes


@pytest.mark.parametrize("threshold", [0.5, 3.2, 40.8, 61.2, 100.0, 200.5, 254.5])
def test_the_search_finds_the_boundary_to_one_count(threshold: float) -> None:
    duties, probes = _search(threshold)
    zone = deadzone_from_probes(1, probes)
    assert zone.deadzone_pwm == int(threshold)
    assert zone.first_open_pwm == int(threshold) + 1
    assert zone.contradicting == 0
    assert len(duties) <= 14
    if zone.deadzone_pwm > 0:  # both duties of the boundary are probed twice
        assert duties.count(zone.deadzone_pwm) == 2
    assert duties.count(zone.first_open_pwm) == 2


def test_the_default_plants_dead_zone_takes_ten_probes() -> None:
    duties, _ = _search(40.8)
    assert duties == [16, 32, 64, 48, 40, 44, 42, 41, 40, 41]


def test_no_probe_opening_the_valve_is_a_clear_error() -> None:
    duties, probes = _search(300.0)
    assert duties[-1] == 255
    with pytest.raises(
        CalibrationError, match=r"no probe opened the valve extending: duties up to 255.*supply"
    ):
        deadzone_from_probes(1, probes)
    with pytest.raises(CalibrationError, match="no probe opened the valve retracting"):
        deadzone_from_probes(-1, [])


def _result(duty: int, opened: bool) -> ProbeResult:
    return ProbeResult(1, duty, opened, 0.0, 0.0, 0.5)


def test_a_boundary_that_flickers_by_a_count_is_kept_and_counted() -> None:
    probes = [
        _result(16, False),
        _result(64, True),
        _result(40, False),
        _result(41, True),
        _result(41, False),
    ]
    zone = deadzone_from_probes(1, probes)
    # 40 or 41 each contradict one probe: the larger, so that every nonzero command opens the valve
    assert (zone.deadzone_pwm, zone.first_open_pwm, zone.contradicting) == (41, 64, 1)


def test_probes_that_contradict_each_other_widely_are_refused() -> None:
    probes = [_result(20, True), _result(40, False), _result(60, True), _result(30, False)]
    with pytest.raises(CalibrationError, match="contradict"):
        deadzone_from_probes(1, probes)


def test_only_the_directions_own_probes_count() -> None:
    probes = [ProbeResult(-1, 20, True, 2.0, 0.0, 0.1), _result(30, False), _result(31, True)]
    zone = deadzone_from_probes(1, probes)
    assert zone.deadzone_pwm == 30 and len(zone.probes) == 2
    with pytest.raises(ValueError, match="direction"):
        deadzone_from_probes(0, probes)
