"""Identification of the built-in emulator's nonlinear plant (the previous default, a preset): the paper's
90 % validation fit with the poles reported beside eq 6's and 7's; and the operating point of the validation
data is the estimation data's, never its own."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from ident_data_gen import FORCE_A, FORCE_B, arx_record, prbs

from bench.cli import identify_cmd
from bench.identify.arx import poles
from bench.identify.data import make_data
from bench.identify.paper import paper_model
from bench.identify.pipeline import identify
from bench.identify.structures import parse_structures
from bench.workflows.model_files import load_model
from emulator.plant.presets import PREVIOUS_DEFAULT, preset_path

PRESET_FILE = preset_path(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about the
identification workflow, not about how close the default plant comes to the paper, which docs/plant.md
and the campaign's report measure (the default's position fit is below 90 %)."""

pytestmark = pytest.mark.timeout(240)


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pneumo-bench")
    identify_cmd.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def _pairs_to_complex(pairs: list[list[float]]) -> np.ndarray:
    return np.array([complex(re, im) for re, im in pairs])


@pytest.mark.parametrize(("kind", "equation"), [("force", "eq (7)"), ("position", "eq (6)")])
def test_nonlinear_plant_reaches_the_papers_fit_with_poles_beside_the_papers(
    kind: str, equation: str, tmp_path, capsys
) -> None:
    argv = ["identify", "--model", kind, "--plant", "nonlinear", "--plant-params", str(PRESET_FILE)]
    argv += ["--json", "--out", str(tmp_path)]
    assert run_cli(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    model = load_model(tmp_path / "model.json")
    assert model.fit_pct >= 90.0
    assert model.extra["stable"]
    assert model.extra["paper_equation"] == equation == summary["paper_equation"]
    np.testing.assert_allclose(
        np.sort_complex(_pairs_to_complex(model.extra["paper_poles"])),
        np.sort_complex(poles(paper_model(kind))),
        atol=1e-9,
    )
    # the slowest pole (the near-integrator of eq 6, the 212 ms lag of eq 7) is the paper's
    identified = _pairs_to_complex(model.extra["poles"])
    assert abs(identified[0] - poles(paper_model(kind))[0]) < 0.02
    report = (tmp_path / "report.md").read_text()
    assert f"paper {equation}" in report


def test_validation_data_keeps_the_estimation_operating_point() -> None:
    rng = np.random.default_rng(7)
    u = prbs(rng, 2000, 20.0, 4) + 62.0
    y = arx_record(FORCE_A, FORCE_B, u - 62.0, 0.01, rng) + 40.0
    y[1000:] += 5.0  # the validation half sits 5 N higher (e.g. a drifting sensor offset)
    result = identify(
        make_data(u, y, 0.01), parse_structures("3-3-1"), detrend="mean", estimation_fraction=0.5
    )
    assert result.u_offset == pytest.approx(np.mean(u[:1000]))
    assert result.y_offset == pytest.approx(np.mean(y[:1000]))
    # the validation data is shifted by the estimation means, so its 5 N offset stays visible to the fit
    np.testing.assert_allclose(result.validation.segments[0].y, y[1000:] - np.mean(y[:1000]))
    np.testing.assert_allclose(result.validation.segments[0].u, u[1000:] - np.mean(u[:1000]))
    assert result.chosen.fit_pct < 90.0
