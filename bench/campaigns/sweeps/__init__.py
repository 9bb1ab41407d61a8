"""The sweeps that ship with the bench, each over a built-in campaign (``../paper.toml``):

    pneumo-bench sweep run robustness     # the paper's designs over bore, friction, supply, volume, payload
    pneumo-bench sweep run design         # the position design over psi and the coincidence point n

Each is a ``<name>.toml`` file of this package; copy one next to a campaign of your own to start a new one.
"""

from __future__ import annotations

from pathlib import Path

from bench.campaigns import builtin_files, resolve_file

FOLDER: Path = Path(__file__).resolve().parent
"""Where the built-in sweep files are (inside the installed package)."""


def builtin_sweeps() -> dict[str, Path]:
    """Name -> file of every built-in sweep."""
    return builtin_files(FOLDER)


def resolve_sweep(text: str | Path) -> Path:
    """The sweep file ``text`` names: an existing file, else a built-in sweep's name (UsageError naming the
    built-in ones when it is neither)."""
    return resolve_file(text, builtin_sweeps(), "sweep")
