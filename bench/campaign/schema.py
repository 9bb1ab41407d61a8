"""A validated campaign: typed, immutable, built once from a TOML file by :mod:`bench.campaign.loader`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.experiments.kind import ExperimentKind
from bench.experiments.kinds import KINDS
from bench.experiments.plan import Plan

COLUMNS: tuple[str, ...] = ("simulation", "experiment", "paper_law")
"""The result columns, in the order they run: the paper's two (the linear plant of eq 6/7, then the
nonlinear plant or the real hardware), then ``paper_law``: the experiment column's target again with the
paper's own PFC-O law and no valve compensation, reported beside the experiment and never gated, so a reader
sees what the offset-free law and the compensation add (docs/paper.md, Offset)."""

HARDWARE_COLUMNS: tuple[str, ...] = ("experiment", "paper_law")
"""The columns that run on the hardware at ``--port`` when one is given (else on the built-in emulator)."""

EXPERIMENT_KEYS: Mapping[str, str] = {
    "name": "the experiment's name: lower case letters, digits, '_' or '-' (it names the run files)",
    "kind": "what it does: one of the kinds below",
    "repeats": "how many times each variant runs (default 1, at most 100)",
    "columns": "the result columns it runs on (default: every column of the campaign)",
    "registers": "REGISTER = value settings written before this experiment only, over the campaign's and "
    "the column's (engineering units, docs/protocol.md)",
    "plant_params": "emulated plant parameters for this experiment only, merged over the column's "
    "(docs/plant.md; ignored on hardware)",
}
"""The keys every ``[[experiment]]`` table may hold besides its kind's parameters, and what each means."""

REPORT_EXPERIMENT_KINDS: Mapping[str, str] = {
    "table1": "position_step",
    "table2": "force_step",
    "table3": "compliance_mass",
    "table1_sweep": "position_step_sweep",
    "table2_sweep": "force_step_sweep",
    "compliance": "compliance",
}
"""The keys of a campaign's ``[report]`` that name an experiment, and the kind each needs (the paper's tables
and figures each experiment fills)."""


def merge_tables(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` merged into ``base``, table by table (a plain copy of both; inputs unchanged)."""
    out: dict[str, Any] = {k: (merge_tables(v, {}) if isinstance(v, Mapping) else v) for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge_tables(out[k], v)
        else:
            out[k] = merge_tables(v, {}) if isinstance(v, Mapping) else v
    return out


@dataclass(frozen=True, slots=True)
class ColumnSpec:
    """One result column: which emulated plant runs it, and register settings for that column only."""

    name: str
    plant: str
    registers: Mapping[str, float]
    plant_params: Mapping[str, Any] = field(default_factory=dict)
    """Overrides of the emulated plant's parameters (the emulator's ``--plant-params`` file layout, e.g.
    ``{"mechanics": {"mounting": "vertical"}}``); ignored when the column runs on hardware."""
    calibrate_valves: bool = False
    """Measure the valves' dead zone and speed characteristic on the column's board before its first run
    (``pneumo-bench calibrate``, docs/calibration.md) and write the compensation registers it derives into
    every run of the column, over the column's own settings of them."""


@dataclass(frozen=True, slots=True)
class ExperimentSpec:
    """One ``[[experiment]]`` entry: a kind with its parameters, repeats, columns and register settings."""

    name: str
    kind: str
    params: Mapping[str, Any]
    """Validated parameters; a swept parameter holds its first value here."""
    sweep: tuple[str, tuple[Any, ...]] | None
    repeats: int
    columns: tuple[str, ...]
    registers: Mapping[str, float]
    index: int
    """Position in the file (``experiment[index]`` in error messages)."""
    plant_params: Mapping[str, Any] = field(default_factory=dict)
    """Plant parameter overrides for this experiment, over the column's (emulated columns only)."""

    @property
    def kind_def(self) -> ExperimentKind:
        """The kind's definition in :data:`bench.experiments.kinds.KINDS`."""
        return KINDS[self.kind]

    def variants(self) -> tuple[tuple[str, Mapping[str, Any]], ...]:
        """(variant label, parameters) per swept value; one unlabeled variant without a sweep."""
        if self.sweep is None:
            return (("", self.params),)
        name, values = self.sweep
        return tuple((f"{name}={v:g}", {**self.params, name: v}) for v in values)


@dataclass(frozen=True, slots=True)
class ReportSpec:
    """Which experiments fill the paper's tables and figures (None: the campaign has none)."""

    table1: str | None
    """Table 1's step (a position_step)."""
    table2: str | None
    """Table 2's step (a force_step)."""
    table3: str | None
    """Table 3 (a compliance_mass swept over ks)."""
    deflection_delays_s: tuple[float, ...]
    """Delays after the mass event at which Table 3's deflection is read besides its peak."""
    table1_sweep: str | None = None
    """Table 1's sweep of steps (a position_step_sweep swept over step_mm)."""
    table2_sweep: str | None = None
    """Table 2's sweep of steps (a force_step_sweep swept over step_n)."""
    compliance: str | None = None
    """Figures 16-17 (a compliance swept over ks), whose qualitative statements the report checks."""


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a campaign: a column, an experiment variant and a repeat (1-based)."""

    column: str
    experiment: ExperimentSpec
    variant: str
    repeat: int
    params: Mapping[str, Any]
    registers: Mapping[str, float]
    """Campaign-wide, then column, then experiment register settings (later ones win)."""
    plant_params: Mapping[str, Any] = field(default_factory=dict)
    """The column's plant parameter overrides with the experiment's merged over them."""

    @property
    def key(self) -> str:
        """Stable identifier, e.g. ``experiment/compliance_mass[ks_n_per_mm=0.5]/r1``."""
        variant = f"[{self.variant}]" if self.variant else ""
        return f"{self.column}/{self.experiment.name}{variant}/r{self.repeat}"

    @property
    def file_stem(self) -> str:
        """File-system safe name of the run's database and CSV within its column's folder."""
        variant = f".{self.variant.replace('=', '-')}" if self.variant else ""
        return f"{self.experiment.name}{variant}.r{self.repeat}"

    def plan(self) -> Plan:
        """The plan over device time for this run."""
        return self.experiment.kind_def.build(self.params)


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """A whole campaign file, validated."""

    path: Path
    sha256: str
    name: str
    description: str
    board: int
    seed: int
    telemetry_period_ticks: int
    columns: tuple[ColumnSpec, ...]
    registers: Mapping[str, float]
    experiments: tuple[ExperimentSpec, ...]
    report: ReportSpec
    plant_files: Mapping[str, Path] = field(default_factory=dict)
    """The plant parameter files its columns name: the name as the file gives it -> the file read."""

    def column(self, name: str) -> ColumnSpec:
        """The column called ``name`` (KeyError if the campaign has none)."""
        for c in self.columns:
            if c.name == name:
                return c
        raise KeyError(name)

    def runs(self) -> tuple[RunSpec, ...]:
        """Every run in execution order: column by column, experiments in file order, variants, repeats."""
        out: list[RunSpec] = []
        for col in self.columns:
            for exp in self.experiments:
                if col.name not in exp.columns:
                    continue
                regs = {**self.registers, **col.registers, **exp.registers}
                plant = merge_tables(col.plant_params, exp.plant_params)
                for variant, params in exp.variants():
                    for k in range(1, exp.repeats + 1):
                        out.append(RunSpec(col.name, exp, variant, k, params, regs, plant))
        return tuple(out)

    def device_s(self) -> float:
        """Device time of all runs' plans, s (setup phases included)."""
        return sum(r.plan().device_s for r in self.runs())
