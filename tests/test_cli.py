"""The console scripts exist and answer --help and --version, and the command line loads no more than it
needs: listing the commands imports no numerics, no plotting, no asyncio client and no emulator."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("numpy", "scipy", "matplotlib", "control", "serial_asyncio_fast", "aiomqtt", "emulator", "asyncio")
"""What ``pneumo-bench --help`` and ``--version`` must not import (each is tens to hundreds of ms)."""


@pytest.mark.parametrize("module", ["emulator", "bench.cli"])
def test_version_flag_prints_distribution_version(module: str) -> None:
    code = f"import sys; from {module.split('.')[0]}.cli import main; sys.exit(main(['--version']))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0
    assert out.stdout.strip().split()[-1][0].isdigit()


@pytest.mark.parametrize("argv", [["--help"], ["--version"], []])
def test_the_command_list_imports_nothing_heavy(argv: list[str]) -> None:
    code = (
        "import contextlib, io, json, sys\n"
        "from bench.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({argv!r})\n"
        "    except SystemExit:\n"
        "        pass\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == []


def test_every_command_is_listed_and_builds_its_own_parser() -> None:
    from bench.cli import build_parser, command_modules

    names = [getattr(m, "NAME", None) for m in command_modules()]
    expected = {"info", "monitor", "set", "export", "ports", "campaign", "identify", "design", "bridge"}
    assert expected <= set(names)
    parser = build_parser()  # every parser, built fully
    for name in filter(None, names):
        help_text = parser._subparsers._group_actions[0].choices[name].format_help()  # type: ignore[union-attr]
        assert "usage: pneumo-bench " + name in help_text


@pytest.mark.parametrize("where", ["missing.csv", "."])
def test_a_csv_that_cannot_be_read_is_refused_before_the_fit_is_imported(tmp_path: Path, where: str) -> None:
    path = tmp_path / where
    code = (
        "import json, sys\n"
        "from bench.cli import main\n"
        f"code = main(['identify', '--from-csv', {str(path)!r}, '--input', 'pwm', '--output', 'position_mm',"
        " '--ts', '0.01'])\n"
        "print(json.dumps([code, [m for m in ('scipy', 'control') if m in sys.modules]]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert json.loads(out.stdout.splitlines()[-1]) == [2, []], out.stderr
    what = "not found" if where != "." else "is a directory"
    assert f"CSV file {str(path)!r} {what}" in out.stderr
