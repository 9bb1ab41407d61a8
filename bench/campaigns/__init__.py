"""The campaigns that ship with the bench (``paper``: the paper's Tables 1-3), and finding a campaign by
name or path.

    pneumo-bench campaign list            # the built-in campaigns
    pneumo-bench campaign run paper       # a built-in one by name, from any folder
    pneumo-bench campaign run my.toml     # or a file of your own (start from a copy of paper.toml)

Each built-in campaign is a ``<name>.toml`` file of this package, installed with it.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.errors import UsageError
from bench.launcher import check_plant_params

if TYPE_CHECKING:
    from bench.campaign.schema import CampaignSpec

CAMPAIGN_SUFFIX = ".toml"

FOLDER: Path = Path(__file__).resolve().parent
"""Where the built-in campaign files are (inside the installed package)."""


def builtin_files(folder: Path) -> dict[str, Path]:
    """Name -> file of every ``<name>.toml`` in ``folder`` (the built-in campaigns, or the sweeps)."""
    return {path.stem: path for path in sorted(folder.glob(f"*{CAMPAIGN_SUFFIX}"))}


def resolve_file(text: str | Path, builtin: Mapping[str, Path], what: str) -> Path:
    """The file ``text`` names: an existing file, else a built-in one's name (UsageError naming the
    built-in ones, ``what`` being "campaign" or "sweep", when it is neither)."""
    path = Path(text)
    if path.is_file():
        return path
    if str(text) in builtin:
        return builtin[str(text)]
    if path.is_dir():
        raise UsageError(f"{str(text)!r} is a folder, not a {what} file (resume a results folder with "
                         f"'pneumo-bench {what} resume')")  # fmt: skip
    names = ", ".join(builtin) or "none"
    raise UsageError(f"no {what} file {str(text)!r}, and no built-in {what} of that name (built-in: {names})")


def builtin_campaigns() -> dict[str, Path]:
    """Name -> file of every built-in campaign, by name."""
    return builtin_files(FOLDER)


def resolve_campaign(text: str | Path) -> Path:
    """The campaign file ``text`` names: an existing file, else a built-in campaign's name (UsageError naming
    the built-in ones when it is neither)."""
    return resolve_file(text, builtin_campaigns(), "campaign")


def description(path: Path) -> str:
    """The ``[campaign] description`` of a campaign file ('' when it has none or cannot be read)."""

    try:
        with path.open("rb") as fh:
            value = tomllib.load(fh).get("campaign", {}).get("description", "")
    except (OSError, ValueError):
        return ""
    return value if isinstance(value, str) else ""


def check_plants(spec: CampaignSpec, *, hardware: bool = False) -> int:
    """Refuse (UsageError naming the file, the run and the parameter) a campaign whose ``plant_params`` the
    emulator would refuse, before anything moves; with ``hardware`` the experiment column runs on a board and
    its plant parameters are not used. Returns how many distinct parameter sets were checked."""

    seen: set[tuple[str, str]] = set()
    for run in spec.runs():
        if not run.plant_params or (hardware and run.column == "experiment"):
            continue
        plant = spec.column(run.column).plant
        key = (plant, json.dumps(_plain(run.plant_params), sort_keys=True, default=str))
        if key in seen:
            continue
        seen.add(key)
        check_plant_params(plant, run.plant_params, f"{spec.path}: {run.key}: plant_params")
    return len(seen)


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value
