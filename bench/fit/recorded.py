"""The recorded-runs target: the plant that, given the commands of a user's recorded runs, gives the same
position and force traces.

A recording is one of:

- a bench run database (``bench/store``: what ``pneumo-bench campaign run``, ``identify`` or an experiment
  writes): its metadata holds the board's registers at the start (``boards.<address>.registers``) and the
  plan (``plan``: every register write and fixture step with its tick, and the record window); its samples
  the traces. The replay writes the same registers into a reset board, runs the same plan on the candidate
  plant with the same firmware, and compares the window's samples: closed-loop runs replay as closed
  loops, so the comparison is of what the controller made of the plant, as on the rig;
- a CSV (``pneumo-bench export`` or any rig's logger) with the columns ``pwm``, ``position_mm``,
  ``force_n`` and ``tick`` or ``time_s`` (Ts = 0.01 s), optionally ``clamped`` (0/1): the duties are
  applied open loop (the board in open-loop mode, one write per tick), the plant starting at rest at the
  first sample's position.

Each trace is compared by its NRMSE, ||simulated - recorded|| / ||recorded - mean(recorded)|| (1 - fit of
eq 5; the spread at least :data:`SPREAD_FLOOR` RMS): a figure per recording and signal, penalty (NRMSE /
:data:`NRMSE_SCALE`)^2.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.campaign.schema import merge_tables
from bench.experiments.plan import Fixture, Plan, Record, Write
from bench.fit.figures import Figure, loss
from bench.fit.inprocess import run_plan
from bench.fit.paper import Evaluation
from bench.store import RunStore
from emulator.replay import Replay
from protocol.constants import TICK_PERIOD_S, DeviceKind, Mode
from protocol.registers import registers as table_of

NRMSE_SCALE: float = 0.1
"""A trace whose NRMSE is this (a fit of 90 %) costs 1."""

SIGNALS: tuple[str, ...] = ("position_mm", "force_n")
SPREAD_FLOOR: dict[str, float] = {"position_mm": 5.0, "force_n": 5.0}
"""The smallest RMS spread a trace is normalised by (mm, N): a trace the run hardly moves (the position of
a clamped rod) is compared in these units, not blown up by its own spread of a few counts."""
NOT_REPLAYED: frozenset[str] = frozenset({"MODE", "CLEAR_FAULTS"})
"""Registers of a snapshot the replay does not write (the plan drives them)."""


class RecordingError(ValueError):
    """A recording that cannot be replayed: what it lacks, named."""


@dataclass(frozen=True)
class Recording:
    """One recorded run ready to replay: the registers at its start, its plan, the recorded traces over the
    record window (one value per tick), and the plant parameters it needs (a CSV's start position)."""

    name: str
    registers: Mapping[str, float]
    plan: Plan
    traces: Mapping[str, np.ndarray]
    plant: Mapping[str, Any]


def _writable_registers(snapshot: Mapping[str, Any]) -> dict[str, float]:
    writable = {r.name for r in table_of(DeviceKind.ACTUATOR) if r.writable} - NOT_REPLAYED
    return {k: float(v) for k, v in snapshot.items() if k in writable}


def plan_from_description(kind: str, steps: Sequence[Mapping[str, Any]]) -> Plan:
    """The plan a run's metadata describes (:meth:`bench.experiments.plan.Plan.describe`)."""
    out: list[Write | Fixture] = []
    record: Record | None = None
    for step in steps:
        if "record_ticks" in step:
            record = Record(int(step["tick"]), int(step["record_ticks"]))
        elif "write" in step:
            out.append(Write(int(step["tick"]), dict(step["write"]), str(step.get("label", ""))))
        else:
            out.append(
                Fixture(
                    int(step["tick"]), step.get("payload_kg"), step.get("clamped"), str(step.get("label", ""))
                )
            )
    if record is None:
        raise RecordingError("its plan has no record window")
    return Plan(kind, tuple(out), record)


def load_database(path: Path) -> list[Recording]:
    """Every completed run of a run database as a :class:`Recording` (one board: the first)."""
    out = []
    with RunStore.open(path) as store:
        for info in store.runs():
            if not info.completed:
                continue
            meta = info.metadata
            boards = meta.get("boards") or {}
            if not boards:
                raise RecordingError(f"{path} run {info.run_id}: no board registers in its metadata")
            address_text, board = next(iter(boards.items()))
            plan_steps = meta.get("plan")
            if not plan_steps:
                raise RecordingError(f"{path} run {info.run_id}: no plan in its metadata")
            plan = plan_from_description(info.experiment, plan_steps)
            samples = store.samples(info.run_id, int(address_text, 16))
            n = plan.record.duration
            traces = {s: np.full(n, np.nan) for s in SIGNALS}
            for sample in samples:
                k = sample.tick - info.start_tick
                if 0 <= k < n:
                    for s in SIGNALS:
                        traces[s][k] = getattr(sample, s)
            out.append(
                Recording(
                    f"{path.name}#run{info.run_id}",
                    _writable_registers(board.get("registers", {})),
                    plan,
                    traces,
                    {},
                )
            )
    if not out:
        raise RecordingError(f"{path}: no completed run to replay")
    return out


def load_csv(path: Path) -> Recording:
    """A CSV recording (module docstring) as an open-loop replay."""
    with path.open(newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise RecordingError(f"{path}: no samples")
    missing = [c for c in ("pwm", *SIGNALS) if c not in rows[0]]
    if missing or not ("tick" in rows[0] or "time_s" in rows[0]):
        raise RecordingError(
            f"{path}: needs columns pwm, position_mm, force_n and tick or time_s; lacks {missing}"
        )
    try:
        pwm = [round(float(r["pwm"])) for r in rows]
        traces = {s: np.array([float(r[s]) for r in rows]) for s in SIGNALS}
        clamped = (
            [bool(round(float(r["clamped"]))) for r in rows] if "clamped" in rows[0] else [False] * len(rows)
        )
    except ValueError as exc:
        raise RecordingError(f"{path}: {exc}") from None
    steps: list[Write | Fixture] = [Fixture(0, payload_kg=0.0, clamped=clamped[0])]
    last_clamp = clamped[0]
    for k, u in enumerate(pwm):
        if clamped[k] != last_clamp:
            steps.append(Fixture(k, clamped=clamped[k]))
            last_clamp = clamped[k]
        if k == 0 or u != pwm[k - 1]:
            values = (
                {"PWM_OPEN_LOOP": float(u)} if k else {"PWM_OPEN_LOOP": float(u), "MODE": int(Mode.OPEN_LOOP)}
            )
            steps.append(Write(k, values))
    plan = Plan("recorded_open_loop", tuple(steps), Record(0, len(rows)))
    plant = {"initial": {"position_mm": float(traces["position_mm"][0])}}
    return Recording(path.name, {}, plan, traces, plant)


def nrmse(simulated: np.ndarray, recorded: np.ndarray, floor: float = 0.0) -> float:
    """||simulated - recorded|| / ||recorded - mean(recorded)|| over the samples both have, the spread at
    least ``floor`` RMS (:data:`SPREAD_FLOOR`)."""
    ok = np.isfinite(simulated) & np.isfinite(recorded)
    if not np.any(ok):
        return math.nan
    rec = recorded[ok]
    spread = max(float(np.linalg.norm(rec - rec.mean())), floor * math.sqrt(rec.size), 1e-12)
    return float(np.linalg.norm(simulated[ok] - rec)) / spread


class RecordedTarget:
    """A set of recordings as a fit target (module docstring)."""

    def __init__(self, recordings: Sequence[Recording], sources: Sequence[str] = ()) -> None:
        if not recordings:
            raise RecordingError("no recordings")
        self.recordings = list(recordings)
        self.sources = list(sources)

    @classmethod
    def from_paths(cls, paths: Sequence[str | Path]) -> RecordedTarget:
        recordings: list[Recording] = []
        for p in map(Path, paths):
            if not p.is_file():
                raise RecordingError(f"{p}: no such file")
            recordings += [load_csv(p)] if p.suffix.lower() == ".csv" else load_database(p)
        return cls(recordings, [str(p) for p in paths])

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any]) -> RecordedTarget:
        return cls.from_paths(spec["recordings"])

    def spec(self) -> dict[str, Any]:
        return {"recordings": self.sources}

    def device_s(self, held_out: bool = False) -> float:
        return sum(r.plan.device_s for r in self.recordings)

    def evaluate(
        self,
        overrides: Mapping[str, Any],
        *,
        held_out: bool = False,
        keep_runs: bool = False,
        bound: float = math.inf,
    ) -> Evaluation:
        """The NRMSE figures of the plant ``overrides`` on every recording (``bound``: stop after the
        recording whose figures already cost more; the loss is then a lower bound)."""
        t0 = time.perf_counter()
        figures: list[Figure] = []
        failures: list[str] = []
        runs = []
        for rec in self.recordings:
            replay = Replay(merge_tables(overrides, rec.plant))
            run = run_plan(replay, rec.plan, rec.registers, key=rec.name, experiment=rec.plan.kind)
            if run.status != "completed":
                failures.append(f"{rec.name}: {getattr(run, 'error', run.status)}")
            n = len(rec.traces["position_mm"])
            k = np.rint(run.time_s / TICK_PERIOD_S).astype(int)
            for signal in SIGNALS:
                simulated = np.full(n, np.nan)
                ok = (k >= 0) & (k < n)
                simulated[k[ok]] = run.signal(signal.split("_")[0])[ok]
                value = nrmse(simulated, rec.traces[signal], SPREAD_FLOOR[signal])
                figures.append(Figure(f"{rec.name} {signal} NRMSE", value, 0.0, NRMSE_SCALE, "absolute"))
            if keep_runs:
                runs.append(run)
            if loss(figures) > bound:
                return Evaluation(
                    figures, failures, self.device_s(), time.perf_counter() - t0, runs=runs, partial=True
                )
        return Evaluation(figures, failures, self.device_s(), time.perf_counter() - t0, runs=runs)
