"""Model JSON: round trip, required keys, clear errors for broken files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from ident_data_gen import FORCE_A, FORCE_B, arx_record, prbs

from bench.identify.arx import simulate
from bench.identify.data import make_data
from bench.identify.errors import DataError
from bench.identify.model_file import model_from_dict
from bench.identify.pipeline import identify
from bench.identify.structures import parse_structures
from bench.workflows.model_files import load_model, save_model


def test_round_trip_keeps_the_model_and_its_criteria(tmp_path) -> None:
    rng = np.random.default_rng(4)
    u = prbs(rng, 3000, 20.0, 3) + 62.0
    y = arx_record(FORCE_A, FORCE_B, u - 62.0, 0.01, rng) + 99.0
    result = identify(
        make_data(u, y, 0.01, output_name="force_n", output_unit="N", sources=["run.db#1"]),
        parse_structures("2-2-1..3-3-1"),
        detrend="mean",
        estimation_fraction=0.5,
    )
    path = save_model(tmp_path / "out" / "model.json", result.model_file())
    body = json.loads(path.read_text())
    for key in ("na", "nb", "nk", "a", "b", "ts", "fit_pct", "fpe", "sources", "structures", "poles"):
        assert key in body
    assert body["sources"] == ["run.db#1"] and len(body["structures"]) == 4
    loaded = load_model(path)
    assert (loaded.na, loaded.nb, loaded.nk) == (3, 3, 1)
    np.testing.assert_array_equal(loaded.a, result.chosen.model.a)
    # the loaded model simulates like the fitted one, around its operating point
    sim_loaded = simulate(loaded.arx(), u - loaded.u_offset) + loaded.y_offset
    sim_fitted = simulate(result.chosen.model, u - result.u_offset) + result.y_offset
    np.testing.assert_allclose(sim_loaded, sim_fitted, rtol=1e-12)
    assert loaded.extra["loss_v"] == pytest.approx(result.chosen.loss_v)


GOOD = {"na": 1, "nb": 1, "nk": 1, "a": [-0.5], "b": [1.0], "ts": 0.01, "fit_pct": 90.0, "fpe": 0.1}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"na": None}, "missing key\\(s\\) na"),
        ({"a": [-0.5, 0.1]}, "'a' must be a list of 1 numbers"),
        ({"ts": 0}, "'ts' must be positive"),
        ({"nb": 0}, "'nb' must be an integer >= 1"),
        ({"b": ["x"]}, "'b' holds 'x'"),
        ({"format": "other"}, "is not 'pneumo-hil/arx-model'"),
    ],
)
def test_broken_model_files_name_the_key(change, message) -> None:
    body = {**GOOD, **change}
    body = {k: v for k, v in body.items() if v is not None}
    with pytest.raises(DataError, match=message):
        model_from_dict(body)


def test_unreadable_files(tmp_path) -> None:
    with pytest.raises(DataError, match="not found"):
        load_model(tmp_path / "none.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(DataError, match="is not valid JSON"):
        load_model(tmp_path / "x.json")
