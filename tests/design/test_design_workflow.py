"""The design workflow called as a library: a model file and options in, the design's files and the
download out; the paper's models give the register table's defaults on the board."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from paper_design_data import FORCE_A, FORCE_B, FORCE_POLES, POSITION_A, POSITION_B, POSITION_POLES, TS_S

from bench.errors import UsageError
from bench.identify.model_file import ModelFile
from bench.workflows.design import DesignOptions, paper_bank_raw, run_design
from bench.workflows.model_files import save_model
from bench.workflows.session import EmulatorOptions, SessionOptions
from protocol.constants import ControlLaw

pytestmark = pytest.mark.timeout(120)


def model_file(path: Path, a: tuple[float, ...], b: tuple[float, ...], output: str) -> Path:
    model = ModelFile(na=3, nb=3, nk=1, a=a, b=b, ts=TS_S, fit_pct=100.0, fpe=0.0, output=output)
    return save_model(path / "model.json", model)


async def test_the_paper_force_model_designs_the_tables_force_bank(tmp_path: Path) -> None:
    options = DesignOptions(
        model=model_file(tmp_path, FORCE_A, FORCE_B, "force_n"), psi=0.92, observer_poles=FORCE_POLES
    )
    result = await run_design(options)
    assert result.bank == "force" and result.design.gains.n == 2  # the paper's search picks n = 2
    raw = dict(result.body["registers_raw"])
    assert raw == paper_bank_raw("force", list(raw))
    assert result.body["law"] == "offset_free" and result.applied is None
    assert json.loads(result.json_path.read_text()) == result.body
    assert result.markdown_path.exists() and result.figure_path.stat().st_size > 0


async def test_verify_step_needs_apply(tmp_path: Path) -> None:
    path = model_file(tmp_path, FORCE_A, FORCE_B, "force_n")
    with pytest.raises(UsageError, match="--verify-step needs --apply"):
        await run_design(DesignOptions(model=path, psi=0.92, observer_poles=FORCE_POLES, verify_step=5.0))


async def test_apply_downloads_the_bank_and_reads_it_back(tmp_path: Path) -> None:
    options = DesignOptions(
        model=model_file(tmp_path, POSITION_A, POSITION_B, "position_mm"),
        psi=0.95,
        n=2,
        observer_poles=POSITION_POLES,
        law=ControlLaw.PAPER,
        apply=True,
        out=tmp_path / "design",
        session=SessionOptions(emulator=EmulatorOptions(plant="linear")),
    )
    result = await run_design(options)
    assert result.applied is not None and result.applied.verified
    written = dict(result.applied.written)
    assert written.pop("CONTROL_LAW") == int(ControlLaw.PAPER)
    assert written == paper_bank_raw("position", list(written))
    assert result.body["applied"] and result.json_path.parent == tmp_path / "design"
