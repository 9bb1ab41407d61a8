"""``campaign run --plant-params FILE``: a plant parameter file (docs/plant.md) for a whole campaign.

The file is what ``pneumo-emulator --write-plant-template`` writes and every command's ``--plant-params``
takes: a top-level ``kind`` ("nonlinear" or "linear") and its sections. It describes the emulated plant of
every column that runs the built-in emulator with that kind of plant; the column's own ``plant_params``
and an experiment's are merged over it (they state what differs for that column or run: the mass
experiment's vertical mounting). A column of the other kind, or one on the hardware at ``--port``, does not
use it; a file that no column would use is refused.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from bench.campaign.errors import CampaignError
from bench.campaign.schema import HARDWARE_COLUMNS, CampaignSpec, merge_tables
from bench.tomlfile import read_data


def read_plant_params_file(path: Path) -> tuple[str, dict[str, Any]]:
    """(plant kind, tables) of a plant parameter file (CampaignError naming the file and the reason)."""
    table, _ = read_data(path, CampaignError)
    kind = table.pop("kind", None)
    if not isinstance(kind, str):
        raise CampaignError(
            path, "kind", f'required: "nonlinear" or "linear" (the plant it describes), got {kind!r}'
        )
    return kind, table


def with_plant_file(spec: CampaignSpec, path: Path, *, hardware: bool = False) -> CampaignSpec:
    """``spec`` with the plant parameter file at ``path`` under every emulated column of its kind (see the
    module docstring); ``hardware``: the hardware columns run on a board at ``--port``."""
    kind, table = read_plant_params_file(path)
    columns = []
    used = []
    for column in spec.columns:
        if column.plant == kind and not (hardware and column.name in HARDWARE_COLUMNS):
            column = dataclasses.replace(column, plant_params=merge_tables(table, column.plant_params))
            used.append(column.name)
        columns.append(column)
    if not used:
        emulated = [c.name for c in spec.columns if not (hardware and c.name in HARDWARE_COLUMNS)]
        plants = ", ".join(f"{c.name} ({c.plant})" for c in spec.columns if c.name in emulated) or "none"
        raise CampaignError(
            path,
            "kind",
            f"describes a {kind!r} plant, but no column of campaign {spec.name} runs the built-in emulator "
            f"with one (emulated columns: {plants})",
        )
    return dataclasses.replace(spec, columns=tuple(columns))
