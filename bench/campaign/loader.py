"""Read and validate a campaign TOML file before anything moves.

Every error names the file, the dotted key and the reason (:class:`bench.campaign.errors.CampaignError`).
The file's layout (see ``bench/campaigns/paper.toml`` for a full example)::

    [campaign]                      name (required), description, board, seed, telemetry_period_ticks
    [columns.simulation]            plant = "linear" | "nonlinear", registers = { NAME = value, ... }
    [columns.experiment]            the same; with --port the experiment column runs on that hardware
                                    plant_params = { mechanics = { mounting = "vertical" } } (emulator),
                                    or a plant parameter file: plant_params = "my_cylinder.toml"
                                    (TOML or JSON, relative to the campaign file; docs/plant.md)
    [columns.paper_law]             the same, reported beside the experiment and not gated (--port too)
                                    calibrate_valves = true: measure the valves first (nonlinear, hardware)
    [device]                        NAME = value: actuator registers written (idle) before every experiment
    [gains.position|force|compliance]  a, b, kc, kob = [3 numbers], pc (and psi, n): a whole gain bank;
                                    or designed: a, b, psi, n, observer_poles = [3 poles] (bench.design)
    [report]                        table1..3, table1_sweep, table2_sweep, compliance = experiment
                                    names; deflection_delays_s
    [[experiment]]                  name, kind, repeats, columns, registers, plant_params, and the
                                    kind's parameters
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bench.campaign.errors import CampaignError
from bench.campaign.registers import RegisterSettingError, bank_settings, check_settings
from bench.campaign.schema import (
    COLUMNS,
    EXPERIMENT_KEYS,
    REPORT_EXPERIMENT_KINDS,
    CampaignSpec,
    ColumnSpec,
    ExperimentSpec,
    ReportSpec,
)
from bench.experiments.kinds import KINDS
from bench.experiments.params import ParamError, check_params
from bench.launcher import DEFAULT_SEED, PLANTS
from bench.tomlfile import read_data, read_toml
from protocol.constants import ACTUATOR_ADDRESS_MAX, ACTUATOR_ADDRESS_MIN, DEFAULT_ACTUATOR_ADDRESS

MAX_REPEATS: int = 100
"""Most repeats of one experiment a campaign may ask for (a typo guard)."""

DEFAULT_TELEMETRY_PERIOD_TICKS: int = 1
"""Campaigns record every tick (100 Hz) unless their file says otherwise."""

MAX_TELEMETRY_PERIOD_TICKS: int = 100
"""Coarsest telemetry a campaign may ask for: one sample per second of device time."""

DEFAULT_DEFLECTION_DELAYS_S: tuple[float, ...] = (0.5, 1.0, 2.0)
"""Delays after the mass event at which the deflection is reported besides its peak (docs/paper.md,
Compliance)."""

NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]*$")
"""Campaign and experiment names: lower case, digits, '_' and '-' (they become file names)."""

MAX_NAME_CHARS: int = 64
"""Longest campaign or experiment name: a results folder is named ``<campaign>-<time>`` and a run's
database ``<experiment>.<variant>.r<k>.interrupted-<n>.db-wal``, within the 255 bytes a file name may
have."""

TOP_LEVEL = ("campaign", "columns", "device", "gains", "report", "experiment")
CAMPAIGN_KEYS = ("name", "description", "board", "seed", "telemetry_period_ticks")
COLUMN_KEYS = ("plant", "registers", "plant_params", "calibrate_valves")
REPORT_KEYS = (
    "table1",
    "table2",
    "table3",
    "table1_sweep",
    "table2_sweep",
    "compliance",
    "deflection_delays_s",
)
EXPERIMENT_COMMON = tuple(EXPERIMENT_KEYS)

REMOVED_REPORT_KEYS = {
    "table3_metric": "Table 3 is compared on the peak deflection read from the samples; the fitted static "
    "deflection is reported beside it as a labelled extra, so the key was removed",
}
"""Keys older campaign files may hold, and why they are refused."""


class _Ctx:
    """Error construction bound to one file, and the plant parameter files it names."""

    def __init__(self, path: Path, plant_files: Mapping[str, Path] | None = None) -> None:
        self.path = path
        self.given_files = dict(plant_files or {})
        self.plant_files: dict[str, Path] = {}

    def error(self, key: str, reason: str) -> CampaignError:
        return CampaignError(self.path, key, reason)

    def table(self, data: Mapping[str, Any], key: str, name: str) -> Mapping[str, Any]:
        value = data.get(name, {})
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {type(value).__name__}")
        return value

    def only(self, data: Mapping[str, Any], allowed: tuple[str, ...], prefix: str) -> None:
        for k in data:
            if k not in allowed:
                raise self.error(f"{prefix}{k}", f"unknown key (known: {', '.join(allowed)})")

    def integer(self, value: Any, key: str, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {value!r}")
        if not lo <= value <= hi:
            raise self.error(key, f"must be within {lo}..{hi}, got {value}")
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        return value

    def name(self, value: Any, key: str) -> str:
        text = self.string(value, key)
        if len(text) > MAX_NAME_CHARS:
            raise self.error(
                key, f"is {len(text)} characters long, at most {MAX_NAME_CHARS} (it names files and folders)"
            )
        if not NAME_PATTERN.match(text):
            raise self.error(key, f"{text!r} must be lower case letters, digits, '_' or '-' (a file name)")
        return text

    def plant_params(self, table: Any, key: str) -> dict[str, Any]:
        """Plant parameter overrides: a table (its keys are checked by the emulator when it starts)."""
        if not isinstance(table, dict):
            raise self.error(
                key, f"must be a table of plant parameters or a file's name, got {type(table).__name__}"
            )
        if "kind" in table:
            raise self.error(f"{key}.kind", "is set by the column's plant, not here")
        return table

    def plant_file(self, name: str, key: str, plant: str) -> dict[str, Any]:
        """The tables of the plant parameter file a column names (relative to the campaign file, unless
        the file was given, e.g. a results folder's copy); its ``kind``, if stated, must be the column's
        plant."""
        path = self.given_files.get(name, self.path.parent / name)
        try:
            table, _ = read_data(path, CampaignError)
        except CampaignError as exc:
            where = f"{exc.key}: " if exc.key else ""
            raise self.error(key, f"plant parameter file {str(path)!r}: {where}{exc.reason}") from None
        kind = table.pop("kind", plant)
        if kind != plant:
            what = f"plant parameter file {str(path)!r} describes a {kind!r} plant"
            raise self.error(key, f"{what}, the column runs {plant!r}")
        self.plant_files[name] = path
        return table

    def registers(self, table: Any, key: str) -> dict[str, float]:
        if not isinstance(table, dict):
            raise self.error(key, f"must be a table of REGISTER = value, got {type(table).__name__}")
        try:
            return check_settings(table)
        except RegisterSettingError as exc:
            raise self.error(f"{key}.{exc.key}", exc.reason) from None


def load_campaign(path: Path | str, *, plant_files: Mapping[str, Path] | None = None) -> CampaignSpec:
    """Parse and validate the campaign file at ``path`` (nothing is contacted or moved). ``plant_files``:
    where the plant parameter files it names are, by the name it gives them (a results folder keeps copies;
    default: relative to the campaign file)."""
    p = Path(path)
    data, sha256 = read_toml(p, CampaignError)
    return parse_campaign(data, p, sha256, plant_files=plant_files)


def _columns(ctx: _Ctx, data: Mapping[str, Any]) -> tuple[ColumnSpec, ...]:
    table = ctx.table(data, "columns", "columns")
    if not table:
        raise ctx.error("columns", f"at least one column is needed ({' or '.join(COLUMNS)})")
    ctx.only(table, COLUMNS, "columns.")
    out = []
    for name in COLUMNS:
        if name not in table:
            continue
        key = f"columns.{name}"
        col = ctx.table(table, key, name)
        ctx.only(col, COLUMN_KEYS, f"{key}.")
        if "plant" not in col:
            raise ctx.error(f"{key}.plant", f"required ({' or '.join(PLANTS)})")
        plant = ctx.string(col["plant"], f"{key}.plant")
        if plant not in PLANTS:
            raise ctx.error(f"{key}.plant", f"must be one of {', '.join(PLANTS)}, got {plant!r}")
        regs = ctx.registers(col.get("registers", {}), f"{key}.registers")
        calibrate = col.get("calibrate_valves", False)
        if not isinstance(calibrate, bool):
            raise ctx.error(f"{key}.calibrate_valves", f"must be true or false, got {calibrate!r}")
        if calibrate and plant == "linear":
            raise ctx.error(
                f"{key}.calibrate_valves", "the linear plant of eq (6)/(7) has no valves to calibrate"
            )
        given = col.get("plant_params", {})
        if isinstance(given, str):
            given = ctx.plant_file(given, f"{key}.plant_params", plant)
        params = ctx.plant_params(given, f"{key}.plant_params")
        out.append(ColumnSpec(name, plant, regs, params, calibrate_valves=calibrate))
    return tuple(out)


def _gains(ctx: _Ctx, data: Mapping[str, Any]) -> dict[str, float]:
    table = ctx.table(data, "gains", "gains")
    out: dict[str, float] = {}
    for bank, values in table.items():
        key = f"gains.{bank}"
        if not isinstance(values, dict):
            raise ctx.error(key, f"must be a table, got {type(values).__name__}")
        try:
            out.update(bank_settings(bank, values))
        except RegisterSettingError as exc:
            sub = "" if exc.key == bank else f".{exc.key}"
            raise ctx.error(f"{key}{sub}", exc.reason) from None
    return out


def _experiment(ctx: _Ctx, i: int, entry: Any, columns: tuple[str, ...]) -> ExperimentSpec:
    key = f"experiment[{i}]"
    if not isinstance(entry, dict):
        raise ctx.error(key, f"must be a table, got {type(entry).__name__}")
    if "name" not in entry:
        raise ctx.error(f"{key}.name", "required")
    name = ctx.name(entry["name"], f"{key}.name")
    if "kind" not in entry:
        raise ctx.error(f"{key}.kind", f"required (one of: {', '.join(KINDS)})")
    kind = ctx.string(entry["kind"], f"{key}.kind")
    if kind not in KINDS:
        raise ctx.error(f"{key}.kind", f"unknown kind {kind!r} (one of: {', '.join(KINDS)})")
    repeats = ctx.integer(entry.get("repeats", 1), f"{key}.repeats", 1, MAX_REPEATS)
    cols_raw = entry.get("columns", list(columns))
    if not isinstance(cols_raw, list) or not cols_raw:
        raise ctx.error(f"{key}.columns", f"must be a non-empty list of column names, got {cols_raw!r}")
    for j, c in enumerate(cols_raw):
        if c not in columns:
            raise ctx.error(
                f"{key}.columns[{j}]", f"{c!r} is not a column of this campaign ({', '.join(columns)})"
            )
    regs = ctx.registers(entry.get("registers", {}), f"{key}.registers")
    given = {k: v for k, v in entry.items() if k not in EXPERIMENT_COMMON}
    kind_def = KINDS[kind]
    try:
        params, sweep = check_params(kind_def.params, given, "")
        for _, variant in ExperimentSpec(name, kind, params, sweep, repeats, (), {}, i).variants():
            kind_def.check(variant)
            kind_def.build(variant)
    except ParamError as exc:
        raise ctx.error(f"{key}.{exc.key}", exc.reason) from None
    plant = ctx.plant_params(entry.get("plant_params", {}), f"{key}.plant_params")
    return ExperimentSpec(name, kind, params, sweep, repeats, tuple(cols_raw), regs, i, plant)


def _report(ctx: _Ctx, data: Mapping[str, Any], experiments: tuple[ExperimentSpec, ...]) -> ReportSpec:
    table = ctx.table(data, "report", "report")
    for key, why in REMOVED_REPORT_KEYS.items():
        if key in table:
            raise ctx.error(f"report.{key}", why)
    ctx.only(table, REPORT_KEYS, "report.")
    by_name = {e.name: e for e in experiments}
    chosen: dict[str, str | None] = {}
    for tkey, kind in REPORT_EXPERIMENT_KINDS.items():
        if tkey in table:
            name = ctx.string(table[tkey], f"report.{tkey}")
            if name not in by_name:
                raise ctx.error(f"report.{tkey}", f"no experiment named {name!r}")
            if by_name[name].kind != kind:
                raise ctx.error(
                    f"report.{tkey}", f"{name!r} is a {by_name[name].kind}, {tkey} needs a {kind}"
                )
            chosen[tkey] = name
        else:
            chosen[tkey] = next((e.name for e in experiments if e.kind == kind), None)
    delays_raw = table.get("deflection_delays_s", list(DEFAULT_DEFLECTION_DELAYS_S))
    if not isinstance(delays_raw, list) or not delays_raw:
        raise ctx.error(
            "report.deflection_delays_s", f"must be a non-empty list of seconds, got {delays_raw!r}"
        )
    delays: list[float] = []
    for j, d in enumerate(delays_raw):
        if isinstance(d, bool) or not isinstance(d, int | float) or not d >= 0:
            raise ctx.error(f"report.deflection_delays_s[{j}]", f"must be a number >= 0 s, got {d!r}")
        delays.append(float(d))
    return ReportSpec(
        chosen["table1"],
        chosen["table2"],
        chosen["table3"],
        tuple(delays),
        table1_sweep=chosen["table1_sweep"],
        table2_sweep=chosen["table2_sweep"],
        compliance=chosen["compliance"],
    )


def parse_campaign(
    data: Mapping[str, Any], path: Path, sha256: str, *, plant_files: Mapping[str, Path] | None = None
) -> CampaignSpec:
    """Validate parsed TOML ``data`` from ``path`` (whose bytes hash to ``sha256``); ``plant_files``: see
    :func:`load_campaign`."""
    ctx = _Ctx(path, plant_files)
    ctx.only(data, TOP_LEVEL, "")
    head = ctx.table(data, "campaign", "campaign")
    ctx.only(head, CAMPAIGN_KEYS, "campaign.")
    if "name" not in head:
        raise ctx.error("campaign.name", "required")
    name = ctx.name(head["name"], "campaign.name")
    description = ctx.string(head.get("description", ""), "campaign.description")
    board = ctx.integer(
        head.get("board", DEFAULT_ACTUATOR_ADDRESS),
        "campaign.board",
        ACTUATOR_ADDRESS_MIN,
        ACTUATOR_ADDRESS_MAX,
    )
    seed = ctx.integer(head.get("seed", DEFAULT_SEED), "campaign.seed", 0, 2**32 - 1)
    period = ctx.integer(
        head.get("telemetry_period_ticks", DEFAULT_TELEMETRY_PERIOD_TICKS),
        "campaign.telemetry_period_ticks",
        1,
        MAX_TELEMETRY_PERIOD_TICKS,
    )
    columns = _columns(ctx, data)
    registers = ctx.registers(data.get("device", {}), "device")
    registers.update(_gains(ctx, data))
    entries = data.get("experiment", [])
    if not isinstance(entries, list) or not entries:
        raise ctx.error("experiment", "at least one [[experiment]] table is needed")
    col_names = tuple(c.name for c in columns)
    experiments = tuple(_experiment(ctx, i, e, col_names) for i, e in enumerate(entries))
    seen: dict[str, int] = {}
    for e in experiments:
        if e.name in seen:
            raise ctx.error(
                f"experiment[{e.index}].name", f"{e.name!r} is already used by experiment[{seen[e.name]}]"
            )
        seen[e.name] = e.index
    report = _report(ctx, data, experiments)
    return CampaignSpec(
        path=path,
        sha256=sha256,
        name=name,
        description=description,
        board=board,
        seed=seed,
        telemetry_period_ticks=period,
        columns=columns,
        registers=registers,
        experiments=experiments,
        report=report,
        plant_files=dict(ctx.plant_files),
    )
