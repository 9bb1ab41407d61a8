"""docs/python-api.md runs as written: its Python blocks, in order, in one namespace (as a notebook would),
from an empty folder; the step they run reaches its setpoint and the plot is written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "python-api.md"
BLOCK = re.compile(r"```python\n(.*?)```", re.DOTALL)

pytestmark = pytest.mark.timeout(240)


def blocks() -> list[str]:
    return BLOCK.findall(DOC.read_text())


def test_the_document_has_the_sync_the_plot_and_the_async_examples() -> None:
    text = "\n".join(blocks())
    for needed in ("SyncBoardClient(", "claim(", "savefig(", "open_session(", "asyncio.run("):
        assert needed in text, needed


def test_the_python_blocks_run_in_order(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__doc_example__"}
    for number, code in enumerate(blocks(), start=1):
        exec(compile(code, f"{DOC.name} block {number}", "exec"), namespace)
    samples = namespace["samples"]
    assert isinstance(samples, list) and len(samples) == 400
    assert samples[-1].setpoint == pytest.approx(120.0)
    assert samples[-1].position_mm == pytest.approx(120.0, abs=0.5)
    assert samples[0].position_mm == pytest.approx(100.0, abs=0.5)
    assert (tmp_path / "step.png").stat().st_size > 10_000
    got = namespace["got"]
    assert isinstance(got, list) and len(got) == 300
    ticks = [s.tick for s in got]
    assert ticks == list(range(ticks[0], ticks[0] + 300))  # no sample lost or repeated
    assert got[-1].position_mm > 110.0  # the async step moved the rod towards 120 mm
