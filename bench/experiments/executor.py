"""Run one plan on a board over the client, recording its window into a run database.

Device time is the time base. On the emulator in lockstep the device only advances while the executor
grants ticks, in chunks: it runs the device to each step's tick, then writes, so every write and fixture
step lands at exactly its tick (the device processes received frames before its next tick). In real time
(hardware) each write is sent ahead as a SyncWrite scheduled at its tick; a fixture step asks the operator
and the rest of the plan is shifted by however long that took. While the plan runs the executor holds the
board's control (``BoardClient.claim``): the client keeps its host watchdog fed, in every time mode, and
lets go when the run ends.

The run's row is created just before the record window opens (its ``start_tick`` is the window's first
tick, so ``time_s`` is 0 there); the window's records go through a :class:`bench.recording.RunRecorder`:
the run database first, then the record stream's views. A window that an operator's delay stretches grows
by that delay, so the record still holds the whole plan. Whatever fails - the board, the link, the store,
the task that records the samples - ends the run ``failed`` with the reason in its metadata and its
events, and propagates (``aborted`` on Ctrl-C or cancellation); a SIGKILL leaves it ``started``
(interrupted).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.client import BoardClient, DeviceIdentity, TelemetryStream
from bench.client.timing import TICK_POLL_MAX_S, TICK_POLL_S
from bench.errors import DeviceError
from bench.experiments import registers as reg
from bench.experiments.hands import FixtureHands, check_mounting
from bench.experiments.plan import Fixture, Plan, Step, Write
from bench.recording import RecordCounts, RecordStream, RunRecorder
from bench.records import run_event
from bench.store import (
    RUN_STATUS_ABORTED,
    RUN_STATUS_COMPLETED,
    RUN_STATUS_FAILED,
    RunStore,
    SampleWriter,
    run_metadata,
)
from protocol.constants import (
    BRIDGE_ADDRESS,
    MAX_SYNC_ENTRIES,
    MAX_WRITE_REGISTERS,
    ErrorCode,
    FaultBit,
    Mode,
    Mounting,
    TimeMode,
)

LOCKSTEP_CHUNK_TICKS: int = 15
"""Lockstep: ticks granted per CREDIT_TICKS write while the executor runs the device forward."""

DURABLE_LEAD_TICKS: int = 20
"""While a window records, a lockstep device is granted at most this many ticks beyond the last tick
committed to the run's database: a SIGKILL of the bench then loses at most 0.2 s of the run's device time."""

DURABLE_STALL_S: float = 1.0
"""At the durable limit with nothing new committed for this long (the writer commits what arrives within
0.2 s), the samples of the ticks past the last commit were lost on the link (the bridge sent them when its
credit ran out): the device is granted one tick more, whose sample shows the gap (docs/protocol.md,
"Telemetry batching"); only ticks whose samples are already lost run beyond the bound."""

LOCKSTEP_LOOKAHEAD_TICKS: int = 30
"""Lockstep: most ticks granted beyond what telemetry shows has run. Grants are the only host frames
meanwhile and telemetry lags the device, so a board may run up to lookahead + chunk ticks between two
frames: that must stay below its host watchdog (WATCHDOG_MS, default 500 ms = 50 ticks). The executor
shrinks both for a shorter watchdog."""

SCHEDULE_LEAD_TICKS: int = 20
"""Real time: a SyncWrite is sent this many ticks (0.2 s) before the tick it is scheduled for."""

SCHEDULE_MIN_LEAD_TICKS: int = 5
"""Real time: a SyncWrite is scheduled for its tick only if that is at least this many ticks (50 ms: a
request's time on a 115200 baud link plus a USB-UART's latency) ahead; else it is moved later."""

TELEMETRY_TAIL_TIMEOUT_S: float = 5.0
"""Wall time to wait for a record window's last samples after the device has run past it."""

Progress = Callable[[int, int], None]
"""Called with (plan ticks done, plan ticks in all) as device time advances."""

ALL_FAULTS = 0xFF
"""CLEAR_FAULTS mask that clears every latched fault."""


@dataclass
class RunOutcome:
    """What one executed plan produced."""

    run_id: int
    db_path: Path
    status: str
    start_tick: int
    """Device tick at the record window's start (time_s = 0)."""
    samples: int
    gaps: int
    lost_samples: int
    events: list[dict[str, Any]] = field(default_factory=list)
    """Each step as executed: plan tick, actual device tick, time from the record start, what it did."""
    device_s: float = 0.0
    wall_s: float = 0.0


@dataclass(frozen=True, slots=True)
class RunLabels:
    """Who a run is in its campaign: named in the run's events (:func:`bench.records.run_event`)."""

    campaign: str | None = None
    experiment: str | None = None
    run: str | None = None


def _chunks(values: Mapping[str, float], size: int) -> list[dict[str, float]]:
    items = list(values.items())
    return [dict(items[i : i + size]) for i in range(0, len(items), size)]


IDLE_NOW_TIMEOUT_S: float = 1.0
"""Longest wait for the idle write of an interrupted or failed run."""


async def idle_now(client: BoardClient, board: int) -> None:
    """Put ``board`` idle at once, shielded from the cancellation that interrupts the run (bounded; a link
    that is gone leaves it to the watchdog). In real time the run's SyncWrites go out up to
    SCHEDULE_LEAD_TICKS ahead of their tick, so one already queued in the bridge may set an active mode
    after the idle write: the board is put idle again once those ticks have run."""

    async def idle_twice() -> None:
        tick = await client.write(board, {reg.MODE: int(Mode.IDLE)})
        if client.time_mode is not TimeMode.LOCKSTEP:
            await client.run_until_tick(tick + SCHEDULE_LEAD_TICKS + 1)
            await client.write(board, {reg.MODE: int(Mode.IDLE)})

    task = asyncio.ensure_future(idle_twice())
    try:
        await asyncio.wait_for(asyncio.shield(task), IDLE_NOW_TIMEOUT_S)
    except (TimeoutError, asyncio.CancelledError, Exception):
        task.cancel()


async def prepare_board(client: BoardClient, board: int, registers: Mapping[str, float]) -> None:
    """Idle the board, clear latched faults and write the settings (idle-only ones included)."""
    await client.write(board, {reg.MODE: int(Mode.IDLE)})
    await client.write(board, {reg.CLEAR_FAULTS: ALL_FAULTS})
    for chunk in _chunks(registers, MAX_WRITE_REGISTERS):
        await client.write(board, chunk)


def lockstep_window(watchdog_ms: float, tick_s: float) -> tuple[int, int]:
    """(chunk, lookahead) in ticks for lockstep grants: the defaults, shrunk so that chunk + lookahead
    stays below the board's host watchdog (``WATCHDOG_MS``; 0 = off)."""
    chunk, lookahead = LOCKSTEP_CHUNK_TICKS, LOCKSTEP_LOOKAHEAD_TICKS
    if watchdog_ms > 0:
        budget = int(watchdog_ms / 1000.0 / tick_s) - 1
        if chunk + lookahead > budget:
            chunk = max(1, budget // 3)
            lookahead = max(0, budget - chunk)
    return chunk, lookahead


def _describe(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}" if str(error) else type(error).__name__


class _RecordedRun:
    """The run a plan records into: opened when its window starts; the telemetry consumer feeds it."""

    def __init__(self, executor: PlanExecutor, stream: RecordStream | None, labels: RunLabels) -> None:
        self._executor = executor
        self._stream = stream
        self._labels = labels
        self.store: RunStore | None = None
        self.writer: SampleWriter | None = None
        self.recorder: RunRecorder | None = None
        self.run_id: int | None = None
        self.start_tick: int | None = None
        self.done = asyncio.Event()
        """Set once the window's last sample is recorded."""
        self.committed = asyncio.Event()
        """Set by the writer after each commit (cleared by whoever waits for the next)."""
        self.steps: list[dict[str, Any]] = []
        self.consumer: asyncio.Task[None] | None = None

    @property
    def counts(self) -> RecordCounts:
        return self.recorder.counts if self.recorder is not None else RecordCounts()

    def _event(self, kind: str, **fields: Any) -> None:
        labels = self._labels
        event = run_event(
            kind,
            campaign=labels.campaign,
            experiment=labels.experiment,
            run=labels.run,
            boards=(self._executor.board,),
            **fields,
        )
        if self.recorder is not None:
            self.recorder.event(event)
        elif self._stream is not None:
            self._stream.publish(event)

    def open(self, db_path: Path, experiment: str, metadata: dict[str, Any], start: int, end: int) -> None:
        executor = self._executor
        tick_s = executor.client.tick_s
        self.store = RunStore.create(db_path)
        self.run_id = self.store.start_run(experiment, metadata, tick_s=tick_s, start_tick=start)
        loop = asyncio.get_running_loop()
        committed = self.committed

        def on_commit(samples: int, gaps: int) -> None:  # in the writer thread
            loop.call_soon_threadsafe(committed.set)

        self.writer = SampleWriter(db_path, self.run_id, tick_s=tick_s, start_tick=start, on_commit=on_commit)
        self.recorder = RunRecorder(
            self.writer, self._stream, start, end, period_ticks=executor.period_ticks, tick_s=tick_s
        )
        self.start_tick = start
        self._event("experiment_started")

    def durable_limit(self) -> int | None:
        """The furthest tick a lockstep device may be granted while the window records: the last tick
        committed to the database plus :data:`DURABLE_LEAD_TICKS` (None when nothing bounds it)."""
        writer, start = self.writer, self.start_tick
        if writer is None or start is None or self.done.is_set():
            return None
        committed = writer.committed_tick
        return (start - 1 if committed is None else committed) + DURABLE_LEAD_TICKS

    async def wait_commit(self, timeout_s: float) -> None:
        """Until the writer commits again (or ``timeout_s``)."""
        self.committed.clear()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self.committed.wait(), timeout_s)

    def stretch(self, after_tick: int, ticks: int) -> None:
        """An operator's delay at ``after_tick``: the window's end moves by ``ticks``."""
        recorder = self.recorder
        if recorder is not None and recorder.end_tick is not None and recorder.end_tick > after_tick:
            recorder.end_tick += ticks

    async def consume(self, telemetry: TelemetryStream) -> None:
        """Record the window's samples as they come (the task ends when the window is complete)."""
        async for sample in telemetry:
            recorder = self.recorder
            if recorder is not None and not self.done.is_set() and recorder.offer(sample):
                self.done.set()

    def check(self) -> None:
        """Raise what the consumer died of, at once: a dead consumer must fail the run, not empty it."""
        consumer = self.consumer
        if consumer is not None and consumer.done() and not consumer.cancelled():
            error = consumer.exception()
            if error is not None:
                raise error

    def tail_gap(self) -> None:
        if self.recorder is not None:
            self.recorder.tail_gap(self._executor.board)

    def announce_failure(self, error: BaseException) -> None:
        """The run failed before its window opened: the views hear it (there is no run to store it in)."""
        self._event("experiment_failed", error=_describe(error))

    def close(self, status: str, error: BaseException | None, wall_s: float) -> None:
        """Record the outcome, commit and end the run (its status the truth); close the database."""
        counts = self.counts
        problems: list[BaseException] = []
        try:
            if status == RUN_STATUS_COMPLETED:
                detail = {"status": status, "samples": counts.samples, "lost_samples": counts.lost_samples}
                self._event("experiment_finished", detail=detail)
            else:
                self._event("experiment_failed", error=_describe(error) if error else status,
                            detail={"status": status})  # fmt: skip
        except Exception as exc:  # the store could not take the event: the run fails
            problems.append(exc)
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception as exc:
                problems.append(exc)
        if self.store is not None:
            try:
                if self.run_id is not None:
                    final = status if not problems else RUN_STATUS_FAILED
                    reason = error or (problems[0] if problems else None)
                    self.store.finish_run(
                        self.run_id,
                        final,
                        extra_metadata={
                            "events": self.steps,
                            "record": {
                                "start_tick": self.start_tick,
                                "end_tick": None if self.recorder is None else self.recorder.end_tick,
                            },
                            "counts": {
                                "samples": counts.samples,
                                "gaps": counts.gaps,
                                "lost_samples": counts.lost_samples,
                            },
                            "first_fault": counts.first_fault,
                            "error": None if reason is None else _describe(reason),
                            "wall_s": wall_s,
                        },
                    )
            finally:
                self.store.close()
        if problems and error is None:
            raise problems[0]


class PlanExecutor:
    """Executes plans on one board of one client (one executor per campaign column)."""

    def __init__(
        self, client: BoardClient, board: int, hands: FixtureHands, *, period_ticks: int = 1
    ) -> None:
        self.client = client
        self.board = board
        self.hands = hands
        self.period_ticks = period_ticks
        self.lockstep = client.time_mode is TimeMode.LOCKSTEP
        self._chunk, self._lookahead = LOCKSTEP_CHUNK_TICKS, LOCKSTEP_LOOKAHEAD_TICKS
        self._run: _RecordedRun | None = None

    async def run(
        self,
        plan: Plan,
        *,
        db_path: Path,
        experiment: str,
        registers: Mapping[str, float],
        campaign_path: Path | None = None,
        extra_metadata: Mapping[str, Any] | None = None,
        progress: Progress | None = None,
        stream: RecordStream | None = None,
        labels: RunLabels | None = None,
    ) -> RunOutcome:
        """Prepare the board, run ``plan``, record its window into a new run in ``db_path``.

        Every record (the window's samples and gaps, the run's started / finished / failed events) is
        stored first, then published to ``stream``'s views. The run's metadata
        (:func:`bench.store.run_metadata`) holds the board's identity and every register value after
        preparation, the campaign file and its hash, the plan, and ``extra_metadata``. Anything that fails
        while recording fails the run (status ``failed``, the reason in its metadata) and propagates.
        """
        wall0 = time.monotonic()
        run = _RecordedRun(self, stream, labels or RunLabels(experiment=experiment))
        self._run = run
        try:
            mounting, identity, snapshot = await self._prepare(plan, experiment, registers)
        except BaseException as exc:
            run.announce_failure(exc)
            raise
        watchdog_ms = float(snapshot.get("WATCHDOG_MS", 0.0))
        self._chunk, self._lookahead = lockstep_window(watchdog_ms, self.client.tick_s)
        telemetry = self.client.telemetry(self.board)
        run.consumer = asyncio.create_task(run.consume(telemetry), name=f"record {experiment}")
        owner = f"experiment {experiment}"
        status = RUN_STATUS_FAILED
        error: BaseException | None = None
        try:
            await self.client.claim([self.board], owner)
            meta = {
                "identity": identity.as_dict(),
                "registers": snapshot,
                "extra": self._extra_metadata(plan, mounting, extra_metadata),
            }
            await self._execute(plan, run, db_path, experiment, campaign_path, meta, progress)
            status = RUN_STATUS_COMPLETED
        except (asyncio.CancelledError, KeyboardInterrupt) as exc:
            status, error = RUN_STATUS_ABORTED, exc
            raise
        except BaseException as exc:
            error = exc
            raise
        finally:
            if status != RUN_STATUS_COMPLETED:  # first of all: an interrupted run leaves the board idle,
                await idle_now(self.client, self.board)  # not tripped later by its watchdog
            await self.client.release([self.board], owner)
            run.consumer.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):  # its error was raised by check()
                await run.consumer
            telemetry.close()
            self._run = None
            run.close(status, error, time.monotonic() - wall0)
        return RunOutcome(
            run_id=run.run_id,  # type: ignore[arg-type]
            db_path=db_path,
            status=status,
            start_tick=run.start_tick or 0,
            samples=run.counts.samples,
            gaps=run.counts.gaps,
            lost_samples=run.counts.lost_samples,
            events=run.steps,
            device_s=plan.device_s,
            wall_s=time.monotonic() - wall0,
        )

    async def _prepare(
        self, plan: Plan, experiment: str, registers: Mapping[str, float]
    ) -> tuple[Mounting | None, DeviceIdentity, dict[str, float | int]]:
        """Bring the board to the run's defined state before anything is recorded: the mounting checked
        against the plan, the fixture reset, ``registers`` written; (mounting, identity, every register
        after preparation). The board then streams telemetry at the executor's period, to it alone."""
        mounting = await check_mounting(self.hands, plan, experiment)
        await self.hands.reset()
        await prepare_board(self.client, self.board, registers)
        identity = await self.client.identify(self.board)
        snapshot = await self.client.snapshot(self.board)
        await self.client.configure_stream(self.period_ticks, [self.board])
        return mounting, identity, snapshot

    def _extra_metadata(
        self, plan: Plan, mounting: Mounting | None, extra_metadata: Mapping[str, Any] | None
    ) -> dict[str, Any]:
        """The run's metadata beyond identity and registers: the caller's, the plan, the mounting, the
        time mode."""
        return {
            **dict(extra_metadata or {}),
            "plan": plan.describe(),
            "mounting": None if mounting is None else mounting.name.lower(),
            "time_mode": "lockstep" if self.lockstep else "realtime",
        }

    async def _execute(
        self,
        plan: Plan,
        run: _RecordedRun,
        db_path: Path,
        experiment: str,
        campaign_path: Path | None,
        meta: dict[str, Any],
        progress: Progress | None,
    ) -> None:
        """The plan's timeline: open the window on time, advance device time, apply each tick's steps."""
        t0 = await self.client.device_tick()
        if not self.lockstep:
            t0 += SCHEDULE_LEAD_TICKS
        shift = 0
        total = plan.end_tick
        for rel, steps in self._timeline(plan):
            target = t0 + shift + rel
            if run.recorder is None and rel >= plan.record.tick:
                # open the window before the device gets there: in real time it does not wait for us
                start = t0 + shift + plan.record.tick
                metadata = run_metadata(
                    port=self.client.url or "",
                    boards={self.board: {"identity": meta["identity"], "registers": meta["registers"]}},
                    campaign_path=campaign_path,
                    extra=meta["extra"],
                )
                run.open(db_path, experiment, metadata, start, start + plan.record.duration)
                await self._advance_to(start, t0 + shift, total, progress)
            if not steps:
                await self._advance_to(target, t0 + shift, total, progress)
                continue
            if self.lockstep or any(isinstance(s, Fixture) for s in steps):
                await self._advance_to(target, t0 + shift, total, progress)
            else:  # real time: send the SyncWrite ahead, scheduled at its tick
                await self._advance_to(target - SCHEDULE_LEAD_TICKS, t0 + shift, total, progress)
            actual = await self._apply(steps, target)
            if actual > target:  # an operator (or the link) took time: everything after moves with it
                shift += actual - target
                run.stretch(target, actual - target)
            for s in steps:
                run.steps.append(self._event(s, rel, actual, run.start_tick))
        await self._advance_to(t0 + shift + plan.end_tick, t0 + shift, total, progress)
        try:
            await asyncio.wait_for(run.done.wait(), TELEMETRY_TAIL_TIMEOUT_S)
        except TimeoutError:  # the window's last samples never came: a gap, not a failure
            run.check()
            run.tail_gap()
        run.check()

    # --- timeline ---------------------------------------------------------------------------------------
    @staticmethod
    def _timeline(plan: Plan) -> list[tuple[int, tuple[Step, ...]]]:
        """Step groups by tick, with an empty group at the record start so the window opens in order."""
        groups = list(plan.groups())
        if not any(t == plan.record.tick for t, _ in groups):
            groups.append((plan.record.tick, ()))
            groups.sort(key=lambda g: g[0])
        return groups

    async def _advance_to(self, tick: int, t0: int, total: int, progress: Progress | None) -> None:
        """Let the device run to ``tick`` (TICK >= tick): lockstep grants, real time waits."""
        if self._run is not None:
            self._run.check()
        if not self.lockstep:
            await self.client.run_until_tick(max(tick, 0))
        else:
            await self._grant_to(tick, t0, total, progress)
        if progress is not None:
            progress(min(max(tick - t0, 0), total), total)

    async def _grant_to(self, tick: int, t0: int, total: int, progress: Progress | None) -> None:
        """Lockstep: grant credit up to ``tick`` in chunks, keeping at most the lookahead granted beyond
        what the device is known to have run (so a grant frame reaches the board within its watchdog),
        never beyond ``tick``, so the next step lands exactly there."""
        client = self.client
        state = await client.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
        granted = state["TICK"] + state["CREDIT_REMAINING"]
        stalled_at, stalled_since = None, 0.0
        while granted < tick:
            run = self._run
            limit = None
            if run is not None:
                run.check()
                limit = run.durable_limit()
                if limit is not None and granted >= limit:
                    await client.settle_ended_grants()  # the samples to commit need every tick granted
                    await run.wait_commit(TICK_POLL_MAX_S)
                    now = asyncio.get_running_loop().time()
                    if limit != stalled_at:
                        stalled_at, stalled_since = limit, now
                    elif now - stalled_since >= DURABLE_STALL_S:
                        await client.grant_ticks(1)  # see DURABLE_STALL_S
                        granted += 1
                        stalled_at = None
                    continue
            ticks_run = client.latest_tick or 0
            if granted - ticks_run < self._lookahead:
                n = min(self._chunk, tick - granted, (limit - granted) if limit is not None else tick)
                await client.grant_ticks(n)
                granted += n
                if progress is not None:
                    progress(min(max(ticks_run - t0, 0), total), total)
                continue
            if not await client.wait_for_tick(granted - self._lookahead + 1, TICK_POLL_S):
                # a grant lost on the link is granted again here: the device would otherwise stop short
                # of what was granted and this loop wait for it forever
                await client.settle_ended_grants()
                await client.device_tick()  # no telemetry (lost, or not streaming): ask the device
        await client.run_until_tick(tick)

    async def _apply(self, steps: tuple[Step, ...], target: int) -> int:
        """Carry out the steps of one tick; return the device tick at which they took effect.

        Lockstep: the device waits at ``target``, so fixture steps and (immediate) writes all land there.
        Real time: fixture steps take effect when done (an operator may take a while); writes go as a
        SyncWrite scheduled at ``target``, or as soon as possible after it when that is already too close.
        """
        actual = target
        changed = False
        for step in steps:
            if isinstance(step, Fixture):
                changed = await self.hands.apply(step) or changed
        if changed and not self.lockstep:
            actual = max(actual, await self.client.device_tick())
        values: dict[str, float] = {}
        for w in steps:
            if isinstance(w, Write):
                values.update(w.values)
        if not values:
            return actual
        at = 0
        if not self.lockstep:
            now = await self.client.device_tick()
            at = actual if now + SCHEDULE_MIN_LEAD_TICKS <= actual else now + SCHEDULE_LEAD_TICKS
            actual = at
        for chunk in _chunks(values, MAX_SYNC_ENTRIES):
            try:
                await self.client.sync_write({self.board: chunk}, at_tick=at)
            except DeviceError as exc:
                if exc.code == ErrorCode.FAULT_ACTIVE:
                    raise await self._fault_error(exc) from exc
                raise
        return actual

    async def _fault_error(self, exc: DeviceError) -> DeviceError:
        """The FAULT_ACTIVE refusal, with the latched faults named (read from the board)."""
        faults = int((await self.client.read_raw(self.board, [reg.FAULTS]))[reg.FAULTS])
        names = ", ".join(f.name or "" for f in FaultBit if f & faults) or "none latched now"
        return DeviceError(exc.address, exc.code, exc.code_name, exc.register, f"latched faults: {names}")

    def _event(self, step: Step, rel: int, actual: int, start_tick: int | None) -> dict[str, Any]:
        tick_s = self.client.tick_s
        since = None if start_tick is None else (actual - start_tick) * tick_s
        base: dict[str, Any] = {"plan_tick": rel, "tick": actual, "time_s": since, "label": step.label}
        if isinstance(step, Write):
            base["write"] = dict(step.values)
        else:
            base["payload_kg"] = step.payload_kg
            base["clamped"] = step.clamped
        return base
