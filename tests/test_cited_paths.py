"""Every repository path a comment, docstring or document cites (``docs/paper.md``,
``tests/protocol/test_protocol_gain_defaults.py``) exists: a reader who follows one finds the file."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("protocol", "emulator", "bench", "firmware", "tests", "docs", "benchmarks", "scripts")
SUFFIXES = {".py", ".md", ".toml", ".js", ".c", ".h"}
CITED = re.compile(r"(?<![\w/.<-])((?:" + "|".join(FOLDERS) + r"|\.ci)/[\w./-]*\w)")
"""A path from the repository's root; a placeholder (``<scheme>``) or a glob (``*``) is no citation."""


def _sources() -> list[Path]:
    files = [p for p in ROOT.glob("*") if p.suffix in SUFFIXES]
    for folder in FOLDERS:
        files += [p for p in (ROOT / folder).rglob("*") if p.suffix in SUFFIXES and p.is_file()]
    return [p for p in files if "cfirmware/firmware" not in p.as_posix()]  # the link to firmware/


def test_every_cited_path_exists() -> None:
    missing = []
    checked = 0
    for source in _sources():
        text = source.read_text(errors="replace")
        for match in CITED.finditer(text):
            cited = match.group(1).rstrip(".")
            if text[match.end(1) : match.end(1) + 1] in ("<", "*", "{"):
                continue
            checked += 1
            # a C source cites its siblings relative to firmware/ (tests/fuzz_board.c)
            if not (ROOT / cited).exists() and not (ROOT / "firmware" / cited).exists():
                missing.append(f"{source.relative_to(ROOT)}: {cited}")
    assert checked > 500  # the citations were found
    assert missing == []
