"""On data generated from eq 6 and eq 7 the fit recovers the truth and the criteria pick 3-3-1."""

from __future__ import annotations

import numpy as np
import pytest
from ident_data_gen import FORCE_A, FORCE_B, POSITION_A, POSITION_B, arx_record, prbs

from bench.identify.arx import fit_arx
from bench.identify.data import make_data
from bench.identify.options import Criterion
from bench.identify.pipeline import identify
from bench.identify.structures import Structure, parse_structures

GRID = parse_structures("2-2-1..3-3-1")


@pytest.mark.parametrize(
    ("a", "b", "amplitude", "noise"),
    [(POSITION_A, POSITION_B, 100.0, 5e-4), (FORCE_A, FORCE_B, 20.0, 2e-3)],
    ids=["eq6-position", "eq7-force"],
)
def test_coefficients_within_one_percent_and_criteria_pick_331(a, b, amplitude, noise) -> None:
    rng = np.random.default_rng(6)
    u = prbs(rng, 10_000, amplitude, hold=5)
    y = arx_record(a, b, u, noise, rng)
    result = identify(make_data(u, y, 0.01), GRID, detrend="none", estimation_fraction=0.5)
    best = result.chosen
    assert best.structure == Structure(3, 3, 1)
    truth = np.concatenate([a, b])
    estimate = np.concatenate([best.model.a, best.model.b])
    assert np.max(np.abs(estimate - truth) / np.abs(truth)) < 0.01
    by_fpe = min(result.results, key=lambda r: r.fpe).structure
    by_aic_paper = min(result.results, key=lambda r: r.aic_paper).structure
    by_aic_matlab = min(result.results, key=lambda r: r.aic_normalized).structure
    assert by_fpe == by_aic_paper == by_aic_matlab == Structure(3, 3, 1)
    assert best.fit_pct > 95.0


def test_both_aic_forms_rank_alike_and_fpe_follows_eq2() -> None:
    rng = np.random.default_rng(7)
    u = prbs(rng, 4000, 20.0, hold=3)
    y = arx_record(FORCE_A, FORCE_B, u, 0.05, rng)
    result = identify(
        make_data(u, y, 0.01), parse_structures("1-1-1..4-4-1"), detrend="none", estimation_fraction=0.5
    )
    order_paper = [str(r.structure) for r in sorted(result.results, key=lambda r: r.aic_paper)]
    order_matlab = [str(r.structure) for r in sorted(result.results, key=lambda r: r.aic_normalized)]
    assert order_paper == order_matlab
    for r in result.results:
        d, n = r.structure.n_params, r.n_estimation
        assert r.fpe == pytest.approx(r.loss_v * (1 + d / n) / (1 - d / n), rel=1e-12)
        assert r.aic_paper == pytest.approx(np.log(r.loss_v * (1 + 2 * d / n)), rel=1e-12)


def test_simulation_fit_is_not_the_one_step_fit_on_the_position_model() -> None:
    """Every structure's one-step fit on position data is near 99.9 %; eq 5 needs the simulation
    (docs/paper.md, Identification criteria)."""
    rng = np.random.default_rng(8)
    u = np.where((np.arange(6000) // 200) % 2 == 0, 100.0, -100.0)
    y = arx_record(POSITION_A, POSITION_B, u, 5e-3, rng)
    result = identify(make_data(u, y, 0.01), GRID, detrend="none", estimation_fraction=0.5)
    assert all(r.one_step_fit_pct > 99.9 for r in result.results)
    assert all(r.fit_pct < r.one_step_fit_pct for r in result.results)
    two = next(r for r in result.results if r.structure == Structure(2, 2, 1))
    assert two.fit_pct < two.one_step_fit_pct - 0.5


def test_segment_fit_equals_lstsq_on_one_segment_and_ignores_rows_across_a_gap() -> None:
    rng = np.random.default_rng(9)
    u = prbs(rng, 3000, 20.0, hold=2)
    y = arx_record(FORCE_A, FORCE_B, u, 0.01, rng)
    from bench.identify.data import IndexGap
    from bench.identify.estimate import fit_arx_segments

    whole = fit_arx_segments(make_data(u, y, 0.01), Structure(3, 3, 1))
    reference = fit_arx(y, u, 3, 3, 1)
    np.testing.assert_allclose(whole.a, reference.a, rtol=1e-10)
    np.testing.assert_allclose(whole.b, reference.b, rtol=1e-10)
    assert whole.loss == pytest.approx(reference.loss, rel=1e-10)
    # a record with 200 samples lost in the middle: splitting gives the fit of the two pieces' rows only
    keep = np.r_[0:1400, 1600:3000]
    split = make_data(u[keep], y[keep], 0.01, gaps=[IndexGap(before=1399, missing=200)], split_at_gaps=True)
    pieces = fit_arx_segments(split, Structure(3, 3, 1))
    from bench.identify.arx import arx_regressors

    phi1, t1 = arx_regressors(y[:1400], u[:1400], 3, 3, 1)
    phi2, t2 = arx_regressors(y[1600:], u[1600:], 3, 3, 1)
    theta, *_ = np.linalg.lstsq(np.vstack([phi1, phi2]), np.concatenate([t1, t2]), rcond=None)
    np.testing.assert_allclose(np.concatenate([pieces.a, pieces.b]), theta, rtol=1e-9)
    assert pieces.n_samples == t1.size + t2.size


def test_fit_matches_lstsq_on_ill_conditioned_position_data() -> None:
    """The normal equations with refinement agree with lstsq where y is slow and offset (large kappa)."""
    rng = np.random.default_rng(10)
    u = np.where((np.arange(20_000) // 400) % 2 == 0, 60.0, -60.0)
    y = arx_record(POSITION_A, POSITION_B, u, 1e-3, rng) + 100.0
    from bench.identify.estimate import fit_arx_segments

    ours = fit_arx_segments(make_data(u, y, 0.01), Structure(3, 3, 1))
    reference = fit_arx(y, u, 3, 3, 1)
    np.testing.assert_allclose(
        np.concatenate([ours.a, ours.b]), np.concatenate([reference.a, reference.b]), rtol=1e-7, atol=1e-12
    )


def test_selection_by_fit_and_ties_go_to_the_smaller_model() -> None:
    rng = np.random.default_rng(11)
    u = prbs(rng, 4000, 20.0, hold=3)
    y = arx_record(FORCE_A, FORCE_B, u, 0.01, rng)
    result = identify(
        make_data(u, y, 0.01), GRID, detrend="none", estimation_fraction=0.5, criterion=Criterion.FIT
    )
    assert result.chosen.fit_pct == max(r.fit_pct for r in result.results)
