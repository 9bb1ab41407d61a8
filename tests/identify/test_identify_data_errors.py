"""Bad data gets a clear error naming the problem; gaps are found from ticks and times."""

from __future__ import annotations

import numpy as np
import pytest
from ident_data_gen import FORCE_A, FORCE_B, arx_record, prbs

from bench.identify.data import (
    IndexGap,
    check_fittable,
    gaps_from_ticks,
    gaps_from_times,
    make_data,
    remove_operating_point,
    split_estimation_validation,
)
from bench.identify.errors import DataError, TelemetryGapError
from bench.identify.estimate import fit_arx_segments
from bench.identify.structures import Structure, parse_structures
from bench.workflows.loaders import load_csv


def test_too_few_samples_for_the_structure() -> None:
    data = make_data([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, 2.0, 0.0], np.arange(9.0), 0.01)
    with pytest.raises(DataError, match="too few samples for structure 3-3-1: 9 sample"):
        check_fittable(data, 3, 3, 1)
    assert check_fittable(data, 1, 1, 1) == 8


def test_constant_input_is_refused() -> None:
    with pytest.raises(DataError, match="input 'pwm' is constant \\(60\\)"):
        fit_arx_segments(make_data(np.full(500, 60.0), np.linspace(0, 1, 500), 0.01), Structure(2, 2, 1))


def test_nan_is_refused_with_its_position() -> None:
    y = np.linspace(0, 1, 100)
    y[42] = np.nan
    with pytest.raises(DataError, match="1 NaN or infinite value\\(s\\), the first at sample 42"):
        make_data(np.ones(100), y, 0.01)


def test_gaps_refused_unless_split() -> None:
    ticks = np.r_[np.arange(100, 200), np.arange(205, 300)]
    gaps = gaps_from_ticks(ticks)
    assert gaps == [IndexGap(before=99, missing=5)]
    u = np.sin(np.arange(ticks.size))
    with pytest.raises(
        TelemetryGapError, match="1 telemetry gap\\(s\\), 5 sample\\(s\\) lost: after sample 99"
    ):
        make_data(u, u, 0.01, gaps=gaps)
    data = make_data(u, u, 0.01, gaps=gaps, split_at_gaps=True)
    assert [len(s) for s in data.segments] == [100, 95]


def test_gaps_from_times_and_bad_time_steps() -> None:
    t = np.r_[np.arange(0, 50) * 0.01, 0.6 + np.arange(0, 50) * 0.01]
    assert gaps_from_times(t, 0.01, 0.5) == [IndexGap(before=49, missing=10)]
    with pytest.raises(DataError, match=r"less than the sample time 0\.01 s: wrong --ts"):
        gaps_from_times([0.0, 0.01, 0.012], 0.01, 0.5)
    with pytest.raises(DataError, match="do not increase at sample 2"):
        gaps_from_ticks([1, 2, 2])


def test_split_and_operating_point() -> None:
    rng = np.random.default_rng(3)
    u = prbs(rng, 1000, 20.0, 3) + 62.0
    y = arx_record(FORCE_A, FORCE_B, u - 62.0, 0.0, rng) + 99.0
    centred, u0, y0 = remove_operating_point(make_data(u, y, 0.01), "mean")
    assert u0 == pytest.approx(np.mean(u)) and y0 == pytest.approx(np.mean(y))
    est, val = split_estimation_validation(centred, 0.6)
    assert (est.n_samples, val.n_samples) == (600, 400)
    with pytest.raises(DataError, match=r"estimation fraction 1\.0"):
        split_estimation_validation(centred, 1.0)
    with pytest.raises(DataError, match="detrend 'linear'"):
        remove_operating_point(centred, "linear")


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("2-2-1..3-3-1", ["2-2-1", "2-3-1", "3-2-1", "3-3-1"]),
        ("3-3-1,2-2-1,3-3-1", ["2-2-1", "3-3-1"]),
        ("1-1-1..1-2-2", ["1-1-1", "1-1-2", "1-2-1", "1-2-2"]),
    ],
)
def test_structure_grid(spec, expected) -> None:
    assert [str(s) for s in parse_structures(spec)] == expected


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("3-3", "expected na-nb-nk"),
        ("3-3-1..2-2-1", "must be <="),
        ("0-1-1", "na >= 1"),
        ("2-2-1,", "empty item"),
    ],
)
def test_bad_structure_specs(spec, message) -> None:
    with pytest.raises(DataError, match=message):
        parse_structures(spec)


def test_csv_loading_errors_and_gap_column(tmp_path) -> None:
    path = tmp_path / "rig.csv"
    path.write_text("time_s,pwm,force_n\n0.00,10,1.0\n0.01,-10,2.0\n0.05,10,1.5\n0.06,-10,0.5\n")
    with pytest.raises(TelemetryGapError, match="3 sample\\(s\\) lost"):
        load_csv(path, input_column="pwm", output_column="force_n", ts_s=0.01, time_tolerance=0.5)
    data = load_csv(
        path, input_column="pwm", output_column="force_n", ts_s=0.01, time_tolerance=0.5, split_at_gaps=True
    )
    assert len(data.segments) == 2 and data.output_unit == "N"
    with pytest.raises(DataError, match="has no column 'position'; its columns are: time_s, pwm, force_n"):
        load_csv(path, input_column="pwm", output_column="position", ts_s=0.01, time_tolerance=0.5)
    bad = tmp_path / "bad.csv"
    bad.write_text("u,y\n1,2\n3,\n")
    with pytest.raises(DataError, match="line 3, column 'y': 'an empty cell' is not a number"):
        load_csv(bad, input_column="u", output_column="y", ts_s=0.01, time_tolerance=0.5)
    with pytest.raises(DataError, match="not found"):
        load_csv(tmp_path / "nope.csv", input_column="u", output_column="y", ts_s=0.01, time_tolerance=0.5)


def test_an_input_of_one_frequency_cannot_determine_a_331_model() -> None:
    """A single sinusoid excites two parameters' worth of dynamics per signal: the regressors lose rank."""
    from scipy.signal import lfilter

    k = np.arange(3000)
    u = 20.0 * np.sin(0.3 * k)
    y = lfilter(np.r_[0.0, FORCE_B], np.r_[1.0, FORCE_A], u)
    with pytest.raises(DataError, match=r"structure 3-3-1: the regressors have rank 5 < 6 parameters"):
        fit_arx_segments(make_data(u, y, 0.01), Structure(3, 3, 1))
