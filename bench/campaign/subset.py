"""A campaign cut to one column and some of its experiments, as parsed TOML: what a sweep task runs.

Whatever is removed, what names it goes with it, so the cut campaign is a valid campaign whenever the whole
one is: the other columns, the experiments not kept, each kept experiment's ``columns`` list (reduced to the
column), and every ``[report]`` key that names an experiment no longer there (the report then fills that
table from the campaign's first experiment of the right kind, or leaves it out). This is the one place that
knows which parts of a campaign name an experiment or a column.
"""

from __future__ import annotations

import copy
from collections.abc import Collection, Mapping
from typing import Any

from bench.campaign.schema import REPORT_EXPERIMENT_KINDS


def subset_campaign(data: Mapping[str, Any], *, column: str, experiments: Collection[str]) -> dict[str, Any]:
    """``data`` (a campaign's parsed TOML; unchanged) with only ``column`` and the ``experiments`` named that
    run on it (see the module docstring). ``column`` must be one of the campaign's (KeyError)."""
    out = copy.deepcopy(dict(data))
    columns = out.get("columns", {})
    out["columns"] = {column: columns[column]}
    kept = []
    for entry in out.get("experiment", []):
        if not isinstance(entry, dict) or entry.get("name") not in experiments:
            continue
        if "columns" in entry:
            if isinstance(entry["columns"], list) and column not in entry["columns"]:
                continue
            entry["columns"] = [column]
        kept.append(entry)
    out["experiment"] = kept
    names = {entry.get("name") for entry in kept}
    report = out.get("report")
    if isinstance(report, dict):
        for key in REPORT_EXPERIMENT_KINDS:
            if key in report and report[key] not in names:
                del report[key]
    return out
