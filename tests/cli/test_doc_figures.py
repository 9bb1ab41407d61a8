"""The measured figures the docs quote follow the code: each is registered in docs/figures.toml with the
command that measures it, and scripts/doc_figures.py reruns those commands (the suite's sources: the
emulator's identifications, the paper's designs, the template plant's limits, the plant's calibration and
closed loop in process, the valve calibration and the commissioned board) and checks every figure within
its stated tolerance. When the plant changes, ``scripts/doc_figures.py --all --update`` rewrites
them; until then this test is red, naming the doc, the text and both values."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import doc_figures  # noqa: E402

pytestmark = pytest.mark.timeout(1200)


def test_every_registered_figure_is_found_once_in_its_doc() -> None:
    sources, figures = doc_figures.load_registry()
    assert figures and all(f.source in sources for f in figures)
    for figure in figures:
        pattern, _ = figure.pattern()
        text = (ROOT / figure.doc).read_text(encoding="utf-8")
        assert len(pattern.findall(text)) == 1, f"{figure.doc}: {figure.text!r}"


def test_every_number_of_a_measured_block_is_a_registered_figure() -> None:
    _, figures = doc_figures.load_registry()
    docs = doc_figures.measured_docs()
    for name in ("design", "plant", "paper", "calibration", "dashboard", "mqtt", "sweeps", "firmware"):
        assert ROOT / "docs" / f"{name}.md" in docs, name
    assert doc_figures.inventory(figures, docs) == []


def test_a_figure_that_moved_is_a_miss_and_update_rewrites_it() -> None:
    _, figures = doc_figures.load_registry()
    (figure,) = [f for f in figures if f.text.startswith("With the host's fallback generator")]
    text = (ROOT / figure.doc).read_text(encoding="utf-8")
    quoted = float(doc_figures.check_figure(figure, text, {"stdout": {"fit_pct": 0.0}}).quoted["fit"])
    moved = {"stdout": {"fit_pct": quoted + 0.7}}
    assert doc_figures.check_figure(figure, text, moved).misses  # beyond the 0.5 tolerance
    assert not doc_figures.check_figure(figure, text, {"stdout": {"fit_pct": quoted + 0.3}}).misses
    rewritten = doc_figures.update_figure(figure, text, {"fit": quoted + 0.7})
    assert not doc_figures.check_figure(figure, rewritten, moved).misses
    assert len(rewritten) == len(text) or abs(len(rewritten) - len(text)) <= 1


def test_the_docs_figures_are_what_the_commands_give_now(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "doc_figures.py"), "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=1100,
        check=False,
    )
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    sources, figures = doc_figures.load_registry()
    suite = [f for f in figures if sources[f.source].suite]
    assert summary["figures"] == len(suite) > 15
    assert summary["missed"] == 0, json.dumps(summary["misses"], indent=1)
    assert done.returncode == 0, done.stdout[-3000:]
