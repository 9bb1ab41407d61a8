"""Read and validate a sweep file before anything runs or is written.

Every error names the file, the dotted key and the reason (:class:`bench.sweep.errors.SweepError`); the
command line exits with code 2 on it. The layout (``bench/campaigns/sweeps/`` holds full examples)::

    [sweep]        name (required), description, campaign (the base campaign file, relative to this one;
                   required), column (default "experiment"), experiments (default: all on the column),
                   sampler = "grid" | "random" | "lhs" | "sobol" (required), samples (not for a grid),
                   seed, timeout_s, retries, traces = "none" | "failed" | "not_passed" | "all", batch_rows
    [[parameter]]  name (bench.sweep.overrides), distribution = "uniform" | "loguniform" | "normal" |
                   "integer" | "choice", and its values: low, high (uniform, loguniform, integer), mean,
                   std, low, high (normal: truncated), values (choice; the default with values), levels
                   (grid points of a uniform or loguniform parameter)
    [[criterion]]  metric = "<run>.<metric>" (e.g. "position_step.settling_s"), min and/or max
    [report]       worst (cases listed), pareto = [2 or 3 metrics] (the design trade-off drawn)

Every point is drawn and checked here too: a value the plant or a register would refuse at any point is a
bad range and refuses the file; a gain design the designer refuses at some point is not (the task records
the refusal: that is what a design sweep finds out).
"""

from __future__ import annotations

import copy
import math
import re
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.campaign.errors import CampaignError
from bench.campaign.loader import MAX_NAME_CHARS as MAX_CAMPAIGN_NAME_CHARS
from bench.campaign.loader import parse_campaign
from bench.campaign.schema import CampaignSpec, RunSpec
from bench.campaigns import check_plants
from bench.errors import UsageError
from bench.sweep import sampling
from bench.sweep.catalog import metric_catalog
from bench.sweep.errors import SweepError
from bench.sweep.overrides import (
    Target,
    TargetError,
    check_target,
    check_task_campaign,
    load_task_campaign,
    nominal_value,
    parse_target,
    task_campaign,
)
from bench.sweep.sampling import DISTRIBUTIONS, SAMPLERS, Design, Distribution
from bench.tomlfile import read_toml

TOP_LEVEL: tuple[str, ...] = ("sweep", "parameter", "criterion", "report")
SWEEP_KEYS: tuple[str, ...] = (
    "name",
    "description",
    "campaign",
    "column",
    "experiments",
    "sampler",
    "samples",
    "seed",
    "timeout_s",
    "retries",
    "traces",
    "batch_rows",
)
CRITERION_KEYS: tuple[str, ...] = ("metric", "min", "max")
REPORT_KEYS: tuple[str, ...] = ("worst", "pareto")

TRACES: tuple[str, ...] = ("none", "failed", "not_passed", "all")
"""Which tasks keep their samples: none; those that did not complete (the default); also those that
completed but missed a criterion; all."""

DEFAULT_COLUMN = "experiment"
DEFAULT_TRACES = "failed"
DEFAULT_RETRIES = 1
MAX_RETRIES = 3
DEFAULT_BATCH_ROWS = 32
"""Rows per Parquet file: a killed driver loses at most this many rows' work (resume redoes them)."""
MAX_BATCH_ROWS = 10_000
MAX_TASKS = 100_000
"""Most tasks one sweep may hold (a typo guard: a grid's size multiplies)."""
MAX_LEVELS = 1000
DEFAULT_WORST = 5
MAX_WORST = 100

TIMEOUT_START_S: float = 30.0
"""Default per-task timeout: this for starting the emulators, plus the task's device time (a lockstep
campaign runs tens of times faster than real time: a task slower than real time is stuck), plus
:data:`CALIBRATION_DEVICE_S` when the column calibrates its valves first."""

CALIBRATION_DEVICE_S: float = 150.0
"""Device time allowed for the valve calibration a column may make before its first run (the procedure ends
on what it measures: 80-100 s on the default plant and at the robustness sweep's corners)."""

NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]*$")
"""Sweep names: lower case, digits, '_' and '-' (they become directory names)."""

NOMINAL_SUFFIX = "-nominal"
"""The nominal campaign's name is the sweep's with this; a task's with ``-t<index>`` (no longer)."""

MAX_NAME_CHARS: int = MAX_CAMPAIGN_NAME_CHARS - len(NOMINAL_SUFFIX)
"""Longest sweep name: its tasks' campaigns are named after it (bench.campaign.loader.MAX_NAME_CHARS)."""


@dataclass(frozen=True, slots=True)
class ParameterSpec:
    """One ``[[parameter]]``: what it addresses, how it is drawn, and its value in the base campaign."""

    name: str
    target: Target
    distribution: Distribution
    nominal: Any
    """The base campaign's value (None for a register it does not set)."""

    @property
    def dtype(self) -> str:
        return self.distribution.dtype


@dataclass(frozen=True, slots=True)
class Criterion:
    """A pass criterion: ``metric`` within [min, max] (either may be open). A missing or NaN metric fails
    (a step that never settles has no settling time)."""

    metric: str
    min: float | None
    max: float | None

    @property
    def label(self) -> str:
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {self.metric} <= {self.max:g}"
        if self.max is not None:
            return f"{self.metric} <= {self.max:g}"
        return f"{self.metric} >= {self.min:g}"

    @property
    def bound(self) -> str:
        """The bound alone: ``<= 1.5``, ``>= 2``, ``within 1..2``."""
        if self.min is not None and self.max is not None:
            return f"within {self.min:g}..{self.max:g}"
        return f"<= {self.max:g}" if self.max is not None else f">= {self.min:g}"

    def holds(self, value: float | None) -> bool:
        if value is None or not math.isfinite(value):
            return False
        if self.min is not None and value < self.min:
            return False
        return not (self.max is not None and value > self.max)


@dataclass(frozen=True, slots=True)
class SweepSpec:
    """A validated sweep file with its base campaign and every point drawn."""

    path: Path
    sha256: str
    name: str
    description: str
    campaign_path: Path
    campaign_sha256: str
    campaign: CampaignSpec
    """The base campaign as its loader validated it (every column and experiment)."""
    campaign_data: Mapping[str, Any]
    """The base campaign's parsed TOML, from which each task's campaign is made."""
    column: str
    experiments: tuple[str, ...]
    parameters: tuple[ParameterSpec, ...]
    sampler: str
    seed: int
    timeout_s: float
    retries: int
    traces: str
    batch_rows: int
    criteria: tuple[Criterion, ...]
    worst: int
    pareto: tuple[str, ...]
    design: Design
    seeds: tuple[int, ...]
    """Each point's campaign seed (:func:`bench.sweep.sampling.task_seeds`)."""
    indices: tuple[int, ...] = ()
    """The points this sweep runs: every point of the design, or on a task budget (``max_tasks``) that many
    spread over it (:func:`bench.sweep.sampling.budget_indices`)."""
    max_tasks: int | None = None
    """The task budget (None: every point)."""
    metrics: Mapping[str, frozenset[str] | None] | None = None
    """Run label -> the metric names its reduction gives (:mod:`bench.sweep.catalog`; None: not known)."""

    @property
    def tasks(self) -> int:
        """The tasks this sweep runs (every point, or the budget's)."""
        return len(self.indices)

    @property
    def points(self) -> int:
        """The points of the sweep's design."""
        return len(self.design)

    def runs(self) -> tuple[RunSpec, ...]:
        """The runs one task executes (the base campaign's, cut to the column and experiments)."""
        return tuple(
            r
            for r in self.campaign.runs()
            if r.column == self.column and r.experiment.name in self.experiments
        )

    def task_device_s(self) -> float:
        """Device time of one task's runs, s."""
        return sum(r.plan().device_s for r in self.runs())

    @property
    def default_timeout_s(self) -> float:
        """The timeout a task gets when the file states none (:data:`TIMEOUT_START_S`)."""
        return default_timeout_s(self.campaign, self.column, self.runs())

    def point(self, i: int) -> tuple[tuple[Target, Any], ...]:
        """(target, value) of every parameter at point ``i``."""
        return tuple((p.target, v) for p, v in zip(self.parameters, self.design.values[i], strict=True))

    def task_campaign(self, i: int) -> dict[str, Any]:
        """The campaign task ``i`` runs (:func:`bench.sweep.overrides.task_campaign`)."""
        return task_campaign(
            self.campaign_data,
            name=f"{self.name}-t{i:05d}",
            seed=self.seeds[i],
            column=self.column,
            experiments=self.experiments,
            assignments=self.point(i),
        )

    def nominal_campaign(self) -> dict[str, Any]:
        """The base campaign cut to the sweep's column and experiments, nothing varied (its own seed)."""
        return task_campaign(
            self.campaign_data,
            name=f"{self.name}{NOMINAL_SUFFIX}",
            seed=self.campaign.seed,
            column=self.column,
            experiments=self.experiments,
            assignments=(),
        )

    @property
    def varies_design(self) -> bool:
        """True when a gain design is varied (a design sweep: the report draws the Pareto front)."""
        return any(p.target.section == "gains" for p in self.parameters)


def default_timeout_s(campaign: CampaignSpec, column: str, runs: Sequence[RunSpec]) -> float:
    """The timeout of a task of ``runs`` on ``column`` when the sweep file states none (see
    :data:`TIMEOUT_START_S`)."""
    calibration = CALIBRATION_DEVICE_S if campaign.column(column).calibrate_valves else 0.0
    return TIMEOUT_START_S + calibration + sum(r.plan().device_s for r in runs)


def run_label(run: RunSpec) -> str:
    """How a row names one run of a task: the experiment, its variant, and its repeat when it repeats."""
    label = run.experiment.name + (f"[{run.variant}]" if run.variant else "")
    return label + (f".r{run.repeat}" if run.experiment.repeats > 1 else "")


class _Ctx:
    """Error construction and type checks bound to one file."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, key: str, reason: str) -> SweepError:
        return SweepError(self.path, key, reason)

    def table(self, data: Mapping[str, Any], name: str) -> Mapping[str, Any]:
        value = data.get(name, {})
        if not isinstance(value, dict):
            raise self.error(name, f"must be a table, got {type(value).__name__}")
        return value

    def tables(self, data: Mapping[str, Any], name: str) -> list[Mapping[str, Any]]:
        value = data.get(name, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(name, f"must be an array of tables ([[{name}]]), got {type(value).__name__}")
        return value

    def only(self, data: Mapping[str, Any], allowed: tuple[str, ...], prefix: str) -> None:
        for k in data:
            if k not in allowed:
                raise self.error(f"{prefix}{k}", f"unknown key (known: {', '.join(allowed)})")

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        return value

    def integer(self, value: Any, key: str, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {value!r}")
        if not lo <= value <= hi:
            raise self.error(key, f"must be within {lo}..{hi}, got {value}")
        return value

    def number(self, value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.error(key, f"must be a finite number, got {value!r}")
        return float(value)


def load_sweep(
    path: Path | str,
    campaign_path: Path | str | None = None,
    *,
    max_tasks: int | None = None,
    plant_files: Mapping[str, Path] | None = None,
) -> SweepSpec:
    """Parse and validate the sweep file at ``path`` (nothing runs, nothing is written). ``campaign_path``
    replaces the file's ``campaign`` and ``plant_files`` the plant parameter files it names (a sweep
    directory resumes from its own copies); ``max_tasks``: run only that many of its points
    (:attr:`SweepSpec.indices`)."""
    p = Path(path)
    data, sha256 = read_toml(p, SweepError)
    return parse_sweep(data, p, sha256, campaign_path, max_tasks=max_tasks, plant_files=plant_files)


def _base_campaign(
    ctx: _Ctx,
    head: Mapping[str, Any],
    override: Path | str | None,
    plant_files: Mapping[str, Path] | None,
) -> tuple[Path, CampaignSpec, dict[str, Any], str]:
    """The base campaign as its loader validates it, and its table as the tasks' campaigns start from: one
    read of the file, and a column's plant parameter file replaced by its tables (a task's campaign then
    holds everything it runs, wherever its worker is)."""
    if "campaign" not in head:
        raise ctx.error("sweep.campaign", "required: the base campaign file, relative to this file")
    given = ctx.string(head["campaign"], "sweep.campaign")
    path = Path(override) if override is not None else (ctx.path.parent / given)
    try:
        data, sha256 = read_toml(path, CampaignError)
        spec = parse_campaign(copy.deepcopy(data), path, sha256, plant_files=plant_files)
    except CampaignError as exc:
        raise ctx.error("sweep.campaign", f"the base campaign is refused: {exc}") from None
    for column in spec.columns:
        if isinstance(data["columns"][column.name].get("plant_params"), str):
            data["columns"][column.name]["plant_params"] = copy.deepcopy(dict(column.plant_params))
    return path, spec, data, sha256


def _column_and_experiments(
    ctx: _Ctx, head: Mapping[str, Any], campaign: CampaignSpec
) -> tuple[str, tuple[str, ...]]:
    names = [c.name for c in campaign.columns]
    default = DEFAULT_COLUMN if DEFAULT_COLUMN in names else names[0]
    column = ctx.string(head.get("column", default), "sweep.column")
    if column not in names:
        raise ctx.error(
            "sweep.column", f"{column!r} is not a column of the base campaign ({', '.join(names)})"
        )
    on_column = [e.name for e in campaign.experiments if column in e.columns]
    given = head.get("experiments", on_column)
    if not isinstance(given, list) or not given or not all(isinstance(e, str) for e in given):
        raise ctx.error("sweep.experiments", f"must be a non-empty list of experiment names, got {given!r}")
    for j, name in enumerate(given):
        if name not in {e.name for e in campaign.experiments}:
            known = ", ".join(e.name for e in campaign.experiments)
            raise ctx.error(
                f"sweep.experiments[{j}]", f"no experiment {name!r} in the base campaign ({known})"
            )
        if name not in on_column:
            raise ctx.error(f"sweep.experiments[{j}]", f"{name!r} does not run on column {column!r}")
        if name in given[:j]:
            raise ctx.error(f"sweep.experiments[{j}]", f"{name!r} is listed twice")
    return column, tuple(e for e in on_column if e in given)


def _distribution(ctx: _Ctx, entry: Mapping[str, Any], key: str, sampler: str) -> Distribution:
    kind = ctx.string(entry.get("distribution", "choice" if "values" in entry else ""), f"{key}.distribution")
    if kind not in DISTRIBUTIONS:
        raise ctx.error(
            f"{key}.distribution",
            f"unknown distribution {kind!r} (one of: {', '.join(DISTRIBUTIONS)}; or give values = [...])",
        )
    needs = {
        "uniform": ("low", "high"),
        "loguniform": ("low", "high"),
        "normal": ("mean", "std", "low", "high"),
        "integer": ("low", "high"),
        "choice": ("values",),
    }[kind]
    allowed = ("name", "distribution", *needs, *(("levels",) if kind in ("uniform", "loguniform") else ()))
    for k in entry:
        if k not in allowed:
            raise ctx.error(f"{key}.{k}", f"not a key of a {kind} parameter (it takes: {', '.join(needs)})")
    for k in needs:
        if k not in entry:
            raise ctx.error(f"{key}.{k}", f"required for a {kind} parameter")
    if kind == "choice":
        values = entry["values"]
        if not isinstance(values, list) or not values:
            raise ctx.error(f"{key}.values", f"must be a non-empty list, got {values!r}")
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        if not (
            numeric or all(isinstance(v, str) for v in values) or all(isinstance(v, bool) for v in values)
        ):
            raise ctx.error(
                f"{key}.values", f"must be all numbers, all strings or all booleans, got {values!r}"
            )
        if numeric and not all(math.isfinite(v) for v in values):
            raise ctx.error(f"{key}.values", f"must be finite, got {values!r}")
        if len(set(values)) != len(values):
            raise ctx.error(f"{key}.values", f"lists a value twice: {values!r}")
        return Distribution(kind, values=tuple(values))
    if kind == "integer":
        lo = ctx.integer(entry["low"], f"{key}.low", -(2**31), 2**31)
        hi = ctx.integer(entry["high"], f"{key}.high", -(2**31), 2**31)
        if hi < lo:
            raise ctx.error(f"{key}.high", f"must be >= low {lo}, got {hi}")
        return Distribution(kind, low=lo, high=hi)
    lo = ctx.number(entry["low"], f"{key}.low")
    hi = ctx.number(entry["high"], f"{key}.high")
    if not hi > lo:
        raise ctx.error(f"{key}.high", f"must be > low {lo:g}, got {hi:g}")
    if kind == "loguniform" and lo <= 0:
        raise ctx.error(f"{key}.low", f"must be > 0 for a loguniform parameter, got {lo:g}")
    mean = std = None
    if kind == "normal":
        mean = ctx.number(entry["mean"], f"{key}.mean")
        std = ctx.number(entry["std"], f"{key}.std")
        if std <= 0:
            raise ctx.error(f"{key}.std", f"must be > 0, got {std:g}")
        if not lo <= mean <= hi:
            raise ctx.error(f"{key}.mean", f"must lie within low..high ({lo:g}..{hi:g}), got {mean:g}")
    levels = None
    if "levels" in entry:
        levels = ctx.integer(entry["levels"], f"{key}.levels", 2, MAX_LEVELS)
    if sampler == "grid" and kind == "normal":
        raise ctx.error(
            f"{key}.distribution", "a grid cannot sweep a normal parameter: give values or levels"
        )
    if sampler == "grid" and levels is None:
        raise ctx.error(f"{key}.levels", f"a grid needs the number of points of a {kind} parameter")
    if sampler != "grid" and levels is not None:
        raise ctx.error(f"{key}.levels", f"only a grid takes levels (the sampler is {sampler!r})")
    return Distribution(kind, low=lo, high=hi, mean=mean, std=std, levels=levels)


def _parameters(
    ctx: _Ctx,
    data: Mapping[str, Any],
    sampler: str,
    campaign_data: Mapping[str, Any],
    column: str,
    plant: str,
) -> tuple[ParameterSpec, ...]:
    entries = ctx.tables(data, "parameter")
    if not entries:
        raise ctx.error("parameter", "at least one [[parameter]] is needed")
    out: list[ParameterSpec] = []
    for i, entry in enumerate(entries):
        key = f"parameter[{i}]"
        if "name" not in entry:
            raise ctx.error(f"{key}.name", "required (e.g. plant.friction.viscous_n_s_m)")
        name = ctx.string(entry["name"], f"{key}.name")
        try:
            target = parse_target(name)
            check_target(target, campaign_data, column, plant)
        except TargetError as exc:
            raise ctx.error(f"{key}.name", str(exc)) from None
        for j, other in enumerate(out):
            if other.target == target:
                raise ctx.error(f"{key}.name", f"{name!r} is already varied by parameter[{j}]")
        dist = _distribution(ctx, entry, key, sampler)
        if target.section == "gains" and target.path[1] == "n" and dist.dtype != "int":
            raise ctx.error(
                f"{key}.distribution", "the coincidence point n takes whole numbers: integer or choice"
            )
        out.append(ParameterSpec(name, target, dist, nominal_value(target, campaign_data, column, plant)))
    return tuple(out)


def _criteria(
    ctx: _Ctx, data: Mapping[str, Any], catalog: Mapping[str, frozenset[str] | None]
) -> tuple[Criterion, ...]:
    out: list[Criterion] = []
    for i, entry in enumerate(ctx.tables(data, "criterion")):
        key = f"criterion[{i}]"
        ctx.only(entry, CRITERION_KEYS, f"{key}.")
        if "metric" not in entry:
            raise ctx.error(f"{key}.metric", "required, e.g. 'position_step.settling_s'")
        metric = _metric_name(ctx, entry["metric"], f"{key}.metric", catalog)
        lo = ctx.number(entry["min"], f"{key}.min") if "min" in entry else None
        hi = ctx.number(entry["max"], f"{key}.max") if "max" in entry else None
        if lo is None and hi is None:
            raise ctx.error(key, "a criterion states min, max or both")
        if lo is not None and hi is not None and lo > hi:
            raise ctx.error(f"{key}.max", f"must be >= min {lo:g}, got {hi:g}")
        out.append(Criterion(metric, lo, hi))
    return tuple(out)


def _metric_name(ctx: _Ctx, value: Any, key: str, catalog: Mapping[str, frozenset[str] | None]) -> str:
    """A metric's name: one of the task's runs, then one of that run's metrics (:mod:`bench.sweep.catalog`;
    the nominal run checks them again on its samples, bench.sweep.runner)."""
    name = ctx.string(value, key)
    labels = sorted(catalog)
    run = next(
        (label for label in sorted(labels, key=len, reverse=True) if name.startswith(label + ".")), None
    )
    if run is None:
        raise ctx.error(
            key, f"{name!r} names no run of the sweep: '<run>.<metric>' with <run> one of {labels}"
        )
    known = catalog[run]
    if known is not None and name not in known:
        raise ctx.error(key, f"run {run} has no metric {name!r}; its metrics: {', '.join(sorted(known))}")
    return name


def _report(
    ctx: _Ctx, data: Mapping[str, Any], catalog: Mapping[str, frozenset[str] | None]
) -> tuple[int, tuple[str, ...]]:
    table = ctx.table(data, "report")
    ctx.only(table, REPORT_KEYS, "report.")
    worst = ctx.integer(table.get("worst", DEFAULT_WORST), "report.worst", 1, MAX_WORST)
    pareto_raw = table.get("pareto", [])
    if not isinstance(pareto_raw, list) or (pareto_raw and not 2 <= len(pareto_raw) <= 3):
        raise ctx.error("report.pareto", f"must list 2 or 3 metrics to minimise, got {pareto_raw!r}")
    pareto = tuple(_metric_name(ctx, m, f"report.pareto[{j}]", catalog) for j, m in enumerate(pareto_raw))
    if len(set(pareto)) != len(pareto):
        raise ctx.error("report.pareto", f"lists a metric twice: {list(pareto)}")
    return worst, pareto


def _design(
    ctx: _Ctx, head: Mapping[str, Any], sampler: str, params: Sequence[ParameterSpec], seed: int
) -> Design:
    dists = [p.distribution for p in params]
    if sampler == "grid":
        if "samples" in head:
            raise ctx.error("sweep.samples", "a grid runs every combination of its values: no samples")
        size = sampling.grid_size(dists)
        if size > MAX_TASKS:
            raise ctx.error("parameter", f"the grid has {size} points, more than {MAX_TASKS}")
        return sampling.draw(dists, sampler, size, seed)
    if "samples" not in head:
        raise ctx.error("sweep.samples", f"required for the {sampler} sampler (the number of tasks)")
    n = ctx.integer(head["samples"], "sweep.samples", 1, MAX_TASKS)
    if sampler == "sobol" and n & (n - 1):
        lower = 1 << (n.bit_length() - 1)
        raise ctx.error(
            "sweep.samples",
            f"Sobol points are balanced only for a power of 2: use {lower} or {lower * 2}, not {n}",
        )
    return sampling.draw(dists, sampler, n, seed)


def parse_sweep(
    data: Mapping[str, Any],
    path: Path,
    sha256: str,
    campaign_path: Path | str | None = None,
    *,
    max_tasks: int | None = None,
    plant_files: Mapping[str, Path] | None = None,
) -> SweepSpec:
    """Validate parsed TOML ``data`` from ``path`` (whose bytes hash to ``sha256``); ``max_tasks`` and
    ``plant_files``: see :func:`load_sweep`."""
    ctx = _Ctx(path)
    ctx.only(data, TOP_LEVEL, "")
    head = ctx.table(data, "sweep")
    ctx.only(head, SWEEP_KEYS, "sweep.")
    name = _name(ctx, head)
    description = ctx.string(head.get("description", ""), "sweep.description")
    cpath, campaign, campaign_data, campaign_sha = _base_campaign(ctx, head, campaign_path, plant_files)
    column, experiments = _column_and_experiments(ctx, head, campaign)
    plant = campaign.column(column).plant
    sampler, seed, retries, traces, batch_rows = _settings(ctx, head)
    params = _parameters(ctx, data, sampler, campaign_data, column, plant)
    runs = [r for r in campaign.runs() if r.column == column and r.experiment.name in experiments]
    catalog = metric_catalog(((r, run_label(r)) for r in runs), campaign.report.deflection_delays_s)
    criteria = _criteria(ctx, data, catalog)
    worst, pareto = _report(ctx, data, catalog)
    design = _design(ctx, head, sampler, params, seed)
    timeout_s = _timeout_s(ctx, head, campaign, column, runs)
    spec = SweepSpec(
        path=path,
        sha256=sha256,
        name=name,
        description=description,
        campaign_path=cpath,
        campaign_sha256=campaign_sha,
        campaign=campaign,
        campaign_data=campaign_data,
        column=column,
        experiments=experiments,
        parameters=params,
        sampler=sampler,
        seed=seed,
        timeout_s=timeout_s,
        retries=retries,
        traces=traces,
        batch_rows=batch_rows,
        criteria=criteria,
        worst=worst,
        pareto=pareto,
        design=design,
        seeds=sampling.task_seeds(seed, len(design)),
        indices=sampling.budget_indices(len(design), max_tasks),
        max_tasks=max_tasks,
        metrics=catalog,
    )
    _check_nominal(ctx, spec)
    _check_points(ctx, spec)
    return spec


def _name(ctx: _Ctx, head: Mapping[str, Any]) -> str:
    """``sweep.name``: required, short and safe as a directory name (it names the sweep's folders)."""
    if "name" not in head:
        raise ctx.error("sweep.name", "required")
    name = ctx.string(head["name"], "sweep.name")
    if len(name) > MAX_NAME_CHARS:
        raise ctx.error(
            "sweep.name", f"is {len(name)} characters long, at most {MAX_NAME_CHARS} (it names folders)"
        )
    if not NAME_PATTERN.match(name):
        raise ctx.error(
            "sweep.name", f"{name!r} must be lower case letters, digits, '_' or '-' (a directory)"
        )
    return name


def _settings(ctx: _Ctx, head: Mapping[str, Any]) -> tuple[str, int, int, str, int]:
    """(sampler, seed, retries, traces, batch rows) of the ``[sweep]`` table, each checked, defaults
    filled in."""
    if "sampler" not in head:
        raise ctx.error("sweep.sampler", f"required (one of: {', '.join(SAMPLERS)})")
    sampler = ctx.string(head["sampler"], "sweep.sampler")
    if sampler not in SAMPLERS:
        raise ctx.error("sweep.sampler", f"unknown sampler {sampler!r} (one of: {', '.join(SAMPLERS)})")
    seed = ctx.integer(head.get("seed", 0), "sweep.seed", 0, 2**63 - 1)
    retries = ctx.integer(head.get("retries", DEFAULT_RETRIES), "sweep.retries", 0, MAX_RETRIES)
    traces = ctx.string(head.get("traces", DEFAULT_TRACES), "sweep.traces")
    if traces not in TRACES:
        raise ctx.error("sweep.traces", f"must be one of {', '.join(TRACES)}, got {traces!r}")
    batch_rows = ctx.integer(
        head.get("batch_rows", DEFAULT_BATCH_ROWS), "sweep.batch_rows", 1, MAX_BATCH_ROWS
    )
    return sampler, seed, retries, traces, batch_rows


def _timeout_s(
    ctx: _Ctx, head: Mapping[str, Any], campaign: CampaignSpec, column: str, runs: Sequence[RunSpec]
) -> float:
    """A task's time limit: ``sweep.timeout_s`` (> 0) or the default from the runs' device time."""
    if "timeout_s" not in head:
        return default_timeout_s(campaign, column, runs)
    timeout_s = ctx.number(head["timeout_s"], "sweep.timeout_s")
    if timeout_s <= 0:
        raise ctx.error("sweep.timeout_s", f"must be > 0 s, got {timeout_s:g}")
    return timeout_s


def _check_nominal(ctx: _Ctx, spec: SweepSpec) -> None:
    """The nominal campaign (the base one cut to the sweep's column and experiments) through what a task's
    worker does with its campaign (:func:`bench.sweep.overrides.load_task_campaign`) and the plant check
    ``campaign run`` makes: ``sweep check`` refuses what ``sweep run`` would."""

    cut = f"the base campaign on column {spec.column!r} with experiments {', '.join(spec.experiments)}"
    with tempfile.TemporaryDirectory(prefix="sweep-check-") as tmp:
        file = Path(tmp) / "campaign.toml"
        try:
            check_plants(load_task_campaign(spec.nominal_campaign(), file))
        except CampaignError as exc:
            where = f"{exc.key}: " if exc.key else ""
            raise ctx.error("sweep.campaign", f"{cut} is refused: {where}{exc.reason}") from None
        except UsageError as exc:
            reason = str(exc).replace(f"{file}: ", "")
            raise ctx.error("sweep.campaign", f"{cut} is refused: {reason}") from None


def _check_points(ctx: _Ctx, spec: SweepSpec) -> None:
    """Every point's campaign through the plant's and the registers' own checks (see the module)."""
    targets = [p.target for p in spec.parameters]
    checked: set[tuple[Any, ...]] = set()
    for i, values in enumerate(spec.design.values):
        if values in checked:
            continue
        checked.add(values)
        try:
            check_task_campaign(spec.task_campaign(i), spec.column, targets)
        except TargetError as exc:
            point = ", ".join(f"{p.name} = {v!r}" for p, v in zip(spec.parameters, values, strict=True))
            key = "parameter"
            for j, param in enumerate(spec.parameters):
                if exc.name is not None and (param.name == exc.name or param.name.startswith(exc.name + "[")):
                    key = f"parameter[{j}]"
            reason = f"the range reaches a value that is refused, at point {i} ({point}): {exc}"
            raise ctx.error(key, reason) from None
