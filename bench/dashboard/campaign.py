"""A campaign's progress as the page's campaign panel shows it: the plan, where it is, and what each run gave.

:class:`CampaignPanel` is fed from two sides of ``campaign run --dashboard``: the campaign's record stream
(run events, :meth:`CampaignPanel.on_record`) and its progress display (:class:`PanelProgress`, the
console progress with every call also told to the panel: runs started, device ticks within a run, runs
finished or skipped, the calibration's and the column's steps). The plan is the campaign's own
(:meth:`bench.campaign.schema.CampaignSpec.runs`): run N of M, its column, experiment, kind and the steps of
its plan with their device times (fixture steps - a mass hung, the rod clamped - and writes), marked done as
device time passes them. Each finished run is read back from its database and summarised as the report
does (:func:`bench.report.analysis.run_summary`, one line by :func:`bench.report.analysis.describe_run`),
in a worker thread. When the campaign ends the panel keeps its final state with the report's scorecard
(``summary.json``) and the report's files, which the dashboard serves.

Thread-safe: a lock guards the state; :meth:`CampaignPanel.snapshot` copies it with a version number, so a
page's frame carries the panel only when something changed.
"""

from __future__ import annotations

import asyncio
import collections
import copy
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from bench.campaign.progress import ConsoleProgress
from bench.campaign.schema import CampaignSpec, RunSpec
from bench.experiments.kinds import KINDS
from bench.experiments.plan import Fixture, Write
from bench.records import Record, RunEvent
from bench.report.kinds import ReportContext
from protocol.constants import TICK_PERIOD_S

LOG_KEPT: Final = 200
"""Progress messages the panel keeps (column changes, calibration steps, failures)."""
FIGURES: Final = ("rise_s", "settling_s", "overshoot_pct", "ess_pct")
"""The key figures a run's row shows when its summary has them (its first step's)."""

log = logging.getLogger(__name__)

Analyse = Callable[[Path], dict[str, Any]]


@dataclass
class PanelRun:
    """One run of the plan and what became of it."""

    index: int
    key: str
    column: str
    experiment: str
    kind: str
    variant: str
    device_s: float
    db: str
    steps: list[dict[str, Any]]
    state: str = "pending"
    """pending, skipped (already completed: a resume), running, completed, failed, aborted."""
    error: str | None = None
    samples: int | None = None
    lost_samples: int | None = None
    wall_s: float | None = None
    summary: str | None = None
    """The report's line for the run (its figures), or why it has none."""
    figures: dict[str, float | None] = field(default_factory=dict)
    verdict: str | None = None

    def wire(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items()}


def plan_steps(run: RunSpec) -> list[dict[str, Any]]:
    """A run's plan as the panel lists it: device time, what happens, whether it is a fixture step."""
    plan = run.plan()
    out: list[dict[str, Any]] = []
    for step in plan.steps:
        t_s = round(step.tick * TICK_PERIOD_S, 3)
        if isinstance(step, Fixture):
            out.append({"t_s": t_s, "what": step.label or step.describe(), "fixture": True})
        elif isinstance(step, Write):
            values = ", ".join(f"{k} {v:g}" for k, v in step.values.items())
            what = f"{step.label}: {values}" if step.label else values
            out.append({"t_s": t_s, "what": what, "fixture": False})
    rec = plan.record
    length = f"record {rec.duration * TICK_PERIOD_S:g} s"
    out.append({"t_s": round(rec.tick * TICK_PERIOD_S, 3), "what": length, "fixture": False})
    out.sort(key=lambda s: s["t_s"])
    return out


def summarise_run(db: Path) -> dict[str, Any]:
    """A finished run's report line, verdict and key figures, read back from its database."""
    from bench.report.analysis import describe_run, run_summary
    from bench.report.runs import read_runs

    runs, bad = read_runs([db])
    if bad:
        return {"summary": f"not readable: {bad[0].reason}", "verdict": "unreadable", "figures": {}}
    if not runs:
        return {"summary": "no run recorded", "verdict": "empty", "figures": {}}
    run = runs[0]
    summary = run_summary(run, ReportContext(kinds=KINDS))  # the report is handed the kinds it reports
    line = describe_run(run, summary, KINDS)
    steps = summary.get("steps") or [summary.get("position_step") or {}]
    first = steps[0] if steps else {}
    figures = {name: first.get(name) for name in FIGURES if name in first}
    failed = "error" in summary or "FAIL" in line or not run.completed
    return {"summary": line or None, "verdict": "FAIL" if failed else "ok", "figures": figures}


class CampaignPanel:
    """The campaign panel's state (module doc)."""

    def __init__(
        self,
        spec: CampaignSpec,
        db_path: Callable[[RunSpec], Path],
        *,
        report_url: str = "/report/",
        analyse: Analyse = summarise_run,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self._lock = threading.Lock()
        self._clock = clock
        self._analyse = analyse
        self.version = 0
        self.name = spec.name
        self.report_url = report_url
        self.runs: dict[str, PanelRun] = {}
        for i, run in enumerate(spec.runs(), start=1):
            self.runs[run.key] = PanelRun(
                index=i,
                key=run.key,
                column=run.column,
                experiment=run.experiment.name,
                kind=run.experiment.kind,
                variant=run.variant,
                device_s=run.plan().device_s,
                db=str(db_path(run)),
                steps=plan_steps(run),
            )
        self.state = "running"
        self.started = clock()
        self.ended: float | None = None
        self.current: str | None = None
        self.fraction = 0.0
        self.step: str | None = None
        """What the procedure in progress is doing (a calibration probe)."""
        self.log: collections.deque[dict[str, Any]] = collections.deque(maxlen=LOG_KEPT)
        self.result: dict[str, Any] | None = None
        self.error: str | None = None
        self._tasks: set[asyncio.Future[Any]] = set()

    # --- the record stream ---------------------------------------------------------------------------------
    def on_record(self, record: Record) -> None:
        """A view of the campaign's record stream: its run events."""
        if not isinstance(record, RunEvent):
            return
        with self._lock:
            run = self.runs.get(record.run or "")
            if record.event == "experiment_started" and run is not None:
                run.state = "running"
                self.current = run.key
                self.fraction = 0.0
            elif record.event == "experiment_failed" and run is not None:
                run.error = record.error
            elif record.event == "campaign_failed":
                self.state = "failed"
                self.error = record.error
                self.ended = self._clock()
            self.version += 1

    # --- the progress display ----------------------------------------------------------------------------
    def message(self, text: str) -> None:
        with self._lock:
            self.log.append({"time": self._clock(), "text": text})
            self.step = None
            self.version += 1

    def step_done(self, text: str) -> None:
        with self._lock:
            self.step = text
            self.version += 1

    def run_started(self, key: str) -> None:
        with self._lock:
            run = self.runs.get(key)
            if run is not None:
                run.state = "running"
                run.error = None
            self.current = key
            self.fraction = 0.0
            self.step = None
            self.version += 1

    def ticks(self, done: int, total: int) -> None:
        fraction = done / total if total else 1.0
        if abs(fraction - self.fraction) < 0.01:
            return
        with self._lock:
            self.fraction = fraction
            self.version += 1

    def skipped(self, key: str) -> None:
        with self._lock:
            run = self.runs.get(key)
            if run is not None:
                run.state = "skipped"
            self.version += 1
        if run is not None:
            self._summarise(run)

    def run_finished(self, key: str, status: str, samples: int, lost_samples: int, wall_s: float) -> None:
        with self._lock:
            run = self.runs.get(key)
            if run is not None:
                run.state = status
                run.samples, run.lost_samples, run.wall_s = samples, lost_samples, round(wall_s, 2)
            if self.current == key:
                self.current = None
            self.version += 1
        if run is not None:
            self._summarise(run)

    def failed_run(self, key: str, error: str) -> None:
        with self._lock:
            run = self.runs.get(key)
            if run is not None:
                run.state = "failed"
                run.error = error
                run.verdict = "FAIL"
            self.version += 1

    def _summarise(self, run: PanelRun) -> None:
        """Read the run back in a worker thread (the campaign goes on meanwhile)."""
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            self._apply_summary(run, self._safe_analyse(Path(run.db)))
            return
        task = loop.run_in_executor(None, self._safe_analyse, Path(run.db))
        self._tasks.add(task)
        task.add_done_callback(lambda t: (self._tasks.discard(t), self._apply_summary(run, t.result())))

    def _safe_analyse(self, db: Path) -> dict[str, Any]:
        try:
            return self._analyse(db)
        except Exception as exc:  # the panel says so; the campaign is not concerned
            log.warning("summarising %s failed: %s", db, exc)
            return {"summary": f"could not be summarised: {exc}", "verdict": "unreadable", "figures": {}}

    def _apply_summary(self, run: PanelRun, found: dict[str, Any]) -> None:
        with self._lock:
            run.summary = found.get("summary")
            run.figures = dict(found.get("figures") or {})
            run.verdict = "FAIL" if run.state not in ("completed", "skipped") else found.get("verdict")
            self.version += 1

    async def settled(self) -> None:
        """Until every finished run's summary is in."""
        while self._tasks:
            await asyncio.gather(*list(self._tasks), return_exceptions=True)

    # --- the end -------------------------------------------------------------------------------------------
    def finished(self, summary_json: Path | None, files: dict[str, str], totals: dict[str, Any]) -> None:
        """The campaign is over: its scorecard (from the report's ``summary.json``) and report files."""
        scorecard: dict[str, Any] = {}
        if summary_json is not None and summary_json.is_file():
            try:
                data = json.loads(summary_json.read_text())
                scorecard = {"counts": data.get("scorecard", {}), "checks": data.get("fidelity", [])}
            except (OSError, ValueError) as exc:
                scorecard = {"error": f"{summary_json}: {exc}"}
        with self._lock:
            self.state = "finished" if self.state != "failed" else "failed"
            self.ended = self._clock()
            self.current = None
            self.result = {"scorecard": scorecard, "files": files, "totals": totals}
            self.version += 1

    def snapshot(self) -> tuple[dict[str, Any], int]:
        """The panel as the page gets it, and its version."""
        with self._lock:
            runs = [r.wire() for r in self.runs.values()]
            counts = collections.Counter(r["state"] for r in runs)
            current = self.runs.get(self.current) if self.current else None
            body = {
                "name": self.name,
                "state": self.state,
                "started": self.started,
                "ended": self.ended,
                "total": len(runs),
                "counts": dict(counts),
                "current": None
                if current is None
                else {"key": current.key, "index": current.index, "fraction": round(self.fraction, 3)},
                "step": self.step,
                "log": list(self.log),
                "runs": runs,
                "result": copy.deepcopy(self.result),
                "error": self.error,
                "report_url": self.report_url,
            }
            return body, self.version


class PanelProgress(ConsoleProgress):
    """The campaign's console progress, every call also told to the panel."""

    def __init__(self, panel: CampaignPanel, total_runs: int, total_device_s: float) -> None:
        super().__init__(total_runs, total_device_s)
        self.panel = panel

    def skipped(self, key: str, device_s: float) -> None:
        super().skipped(key, device_s)
        self.panel.skipped(key)

    def run_started(self, key: str, device_s: float) -> None:
        super().run_started(key, device_s)
        self.panel.run_started(key)

    def ticks(self, done: int, total: int) -> None:
        super().ticks(done, total)
        self.panel.ticks(done, total)

    def run_finished(self, key: str, status: str, samples: int, lost_samples: int, wall_s: float) -> None:
        super().run_finished(key, status, samples, lost_samples, wall_s)
        self.panel.run_finished(key, status, samples, lost_samples, wall_s)

    def run_failed(self, key: str, error: str) -> None:
        super().run_failed(key, error)
        self.panel.failed_run(key, error)

    def message(self, text: str) -> None:
        super().message(text)
        self.panel.message(text)

    def step(self, text: str) -> None:
        super().step(text)
        self.panel.step_done(text)
