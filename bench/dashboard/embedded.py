"""The dashboard's own boards: it streams them itself, through the record stream, into a run database.

Exactly the path of every other recording (:mod:`bench.recording`): each sample goes to a
:class:`bench.recording.RunRecorder`, which writes it to the session's run database first and then hands
it to the stream's views, the dashboard's hub among them. The database (``--db``, or a temporary one for
the session) is what a page that was away longer than the hub's buffer is filled from
(:class:`StoreBackfill`). Device time is kept going as the MQTT bridge does: a TICK read every 100 ms in
real time (a link that went away shows within it), credit grants in lockstep.

**Link loss is ridden out.** When the link goes (an emulator killed, a USB adapter unplugged, the board
stops answering), the run of that connection ends ``failed`` with the reason, the hub marks every board's
link down (pages say why, since when, and when the next attempt is), and the source reopens the link with
capped backoff (:mod:`bench.dashboard.link`) until it answers again or the dashboard is stopped. Each
connection records one run of the session's database; the hub keeps every board's history on one timeline
and counts the stretch in between as an outage (:mod:`bench.dashboard.buffers`).

While a board is in compliance the source reads what telemetry does not carry - its target x_d, ks and kI
- once a second; while OVERRUN is latched, how late the worst tick was.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import shutil
import sqlite3
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from bench.client import BoardClient, TelemetryStream
from bench.dashboard.decimate import bucket_sql, sql_rows_to_buckets
from bench.dashboard.hub import DashboardHub
from bench.dashboard.link import RECONNECT_INITIAL_S, RECONNECT_MAX_S, Connector, retryable
from bench.dashboard.meaning import COMPLIANCE_REGISTERS
from bench.mqtt.backoff import Backoff
from bench.mqtt.topics import format_board, parse_board
from bench.recording import RecordStream, RunRecorder
from bench.records import run_event
from bench.store import (
    RUN_STATUS_ABORTED,
    RUN_STATUS_COMPLETED,
    RUN_STATUS_FAILED,
    RunStore,
    SampleWriter,
    run_metadata,
)
from protocol.constants import FaultBit, Mode, TimeMode

EXPERIMENT: Final = "dashboard"
"""Experiment name of a dashboard session in its run database and events."""
HEARTBEAT_S: Final = 0.1
LOCKSTEP_CHUNK_TICKS: Final = 10
REGISTERS_EVERY_S: Final = 1.0
"""How often a compliance board's x_d, ks and kI (and an OVERRUN board's lateness) are read."""

log = logging.getLogger(__name__)


class StoreBackfill:
    """Buckets of the session's run database (read in a worker thread, its own read-only connection); a
    timeline segment's session is the run that recorded it."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def buckets(
        self, key: str, bucket_ticks: int, parts: list[tuple[int, int, int, int]]
    ) -> list[list[float]]:
        board = parse_board(key.rsplit("/", 1)[-1])
        conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=5.0)
        rows: list[tuple[float, ...]] = []
        try:
            stored = frozenset(
                row[0] for row in conn.execute("SELECT name FROM pragma_table_info('samples')")
            )
            sql = bucket_sql(bucket_ticks, stored)
            for run_id, offset, first_tick, end_tick in parts:
                params = {"run": run_id, "board": board, "t0": first_tick, "t1": end_tick, "off": offset}
                rows.extend(conn.execute(sql, params).fetchall())
        finally:
            conn.close()
        return sql_rows_to_buckets(rows)


class _Stop(Exception):
    """The dashboard is being stopped (not a failure of the link)."""


@dataclass
class EmbeddedSource:
    """Streams ``boards`` of ``client`` into ``hub`` (and the run database) until :meth:`run` is stopped,
    reopening the link through ``connector`` whenever it is lost (module doc)."""

    client: BoardClient
    hub: DashboardHub
    boards: tuple[int, ...]
    connector: Connector | None = None
    period_ticks: int = 1
    db_path: Path | None = None
    port_label: str = ""
    stream: RecordStream = field(default_factory=RecordStream)
    backoff: Backoff = field(default_factory=lambda: Backoff(RECONNECT_INITIAL_S, RECONNECT_MAX_S))
    samples: int = 0
    status: str = "started"
    runs: list[int] = field(default_factory=list)
    reconnects: int = 0
    _tmpdir: Path | None = None
    _path: Path | None = None

    async def run(self, stop: asyncio.Event, ready: asyncio.Event | None = None) -> str:
        """Record and publish until ``stop`` is set; returns the final status of the last run. A failure
        that is not the link's propagates (that run is then ``failed``); without a connector, so does a
        link failure."""
        path = self.db_path
        if path is None:
            self._tmpdir = Path(tempfile.mkdtemp(prefix="pneumo-dashboard-"))
            path = self._tmpdir / "session.db"
        self._path = path
        store = RunStore.create(path)
        self.hub.backfill = StoreBackfill(path)
        self.stream.subscribe(self.hub.on_record, "dashboard")
        self.hub.status = {
            "source": self.port_label or "board",
            "boards": [format_board(b) for b in self.boards],
            "db": str(self.db_path) if self.db_path else None,
        }
        try:
            connected = True
            while not stop.is_set():
                if not connected:
                    connected = await self._reconnect(stop)
                    if not connected:
                        break
                try:
                    self.status = await self._session(store, stop, ready)
                except _Stop:
                    break
                except Exception as exc:
                    if self.connector is None or not retryable(exc):
                        raise
                    self._lost(exc)
                    connected = False
        finally:
            store.close()
        return self.status

    def _lost(self, exc: BaseException) -> None:
        error = _describe(exc)
        log.warning("dashboard: lost the boards (%s); reconnecting", error)
        self.hub.link_down(error, attempt=0, retry_at=None)

    async def _reconnect(self, stop: asyncio.Event) -> bool:
        """Reopen the link until it answers (True) or the dashboard stops (False)."""
        assert self.connector is not None
        while not stop.is_set():
            delay = self.backoff.next_delay()
            self.hub.link_down(
                self.hub.link.get("error", "link lost"),
                attempt=self.backoff.attempt,
                retry_at=time.time() + delay,
            )
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), delay)
            if stop.is_set():
                return False
            try:
                await self.connector.open(self.client)
                for board in self.boards:
                    await self.client.identify(board)
            except Exception as exc:
                if not retryable(exc):
                    raise
                self.hub.link_down(_describe(exc), attempt=self.backoff.attempt, retry_at=None)
                continue
            self.backoff.reset()
            self.reconnects += 1
            self.port_label = self.connector.label
            self.hub.status = {**self.hub.status, "source": self.port_label}
            log.info("dashboard: the boards are back on %s", self.port_label)
            return True
        return False

    async def _session(self, store: RunStore, stop: asyncio.Event, ready: asyncio.Event | None) -> str:
        """One connection's run: identify, record and publish until ``stop`` or the link fails."""
        client = self.client
        assert self._path is not None
        info: dict[int, dict[str, Any]] = {}
        for board in self.boards:
            info[board] = {
                "identity": (await client.identify(board)).as_dict(),
                "registers": await client.snapshot(board),
            }
        start_tick = await client.device_tick()
        meta = run_metadata(port=self.port_label or (client.url or ""), boards=info)
        run_id = store.start_run(EXPERIMENT, meta, tick_s=client.tick_s, start_tick=start_tick)
        self.runs.append(run_id)
        writer = SampleWriter(self._path, run_id, tick_s=client.tick_s, start_tick=start_tick)
        recorder = RunRecorder(writer, self.stream, period_ticks=self.period_ticks, tick_s=client.tick_s)
        streams = {board: client.telemetry(board) for board in self.boards}
        fields: dict[str, Any] = {"experiment": EXPERIMENT, "run": str(run_id), "boards": self.boards}
        for board, facts in info.items():
            simulated = bool(facts["identity"].get("simulated"))
            self.hub.set_extra(format_board(board), {"simulated": simulated})
        self.hub.link_up(session=run_id)
        self.hub.status = {**self.hub.status, "run": run_id}
        tasks: list[asyncio.Task[Any]] = []
        status = RUN_STATUS_FAILED
        error: BaseException | None = None
        try:
            await client.configure_stream(self.period_ticks, list(self.boards))
            recorder.event(run_event("experiment_started", **fields))
            if ready is not None:
                ready.set()
            tasks = [
                asyncio.create_task(self._pump(s, recorder), name=f"dashboard pump {b:#04x}")
                for b, s in streams.items()
            ]
            tasks.append(asyncio.create_task(self._keep_time(), name="dashboard time"))
            tasks.append(asyncio.create_task(self._registers(), name="dashboard registers"))
            waiter = asyncio.create_task(stop.wait(), name="dashboard stop")
            done, _ = await asyncio.wait({*tasks, waiter}, return_when=asyncio.FIRST_COMPLETED)
            waiter.cancel()
            for task in done - {waiter}:
                if task.exception() is not None:
                    raise task.exception()  # type: ignore[misc]
                raise StreamEnded(f"{task.get_name()} ended")
            status = RUN_STATUS_COMPLETED
        except (asyncio.CancelledError, KeyboardInterrupt):
            status = RUN_STATUS_ABORTED
            raise
        except BaseException as exc:
            error = exc
            self.hub.status = {**self.hub.status, "error": _describe(exc)}
            raise
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            for telemetry in streams.values():
                telemetry.close()
            if error is None:
                with contextlib.suppress(Exception):
                    await client.configure_stream(0, [])
            if error is not None:
                recorder.event(run_event("experiment_failed", error=_describe(error), **fields))
            else:
                detail = {"status": status, "samples": self.samples}
                recorder.event(run_event("experiment_finished", detail=detail, **fields))
            try:
                writer.close()
            finally:
                store.finish_run(run_id, status)
        if stop.is_set():
            raise _Stop
        return status

    def cleanup(self) -> None:
        """Remove the temporary run database, if the session made one."""
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    async def _pump(self, telemetry: TelemetryStream, recorder: RunRecorder) -> None:
        last: int | None = None
        async for sample in telemetry:
            if last is not None and sample.tick <= last:
                # the device restarted under an open link (a board power-cycled behind its adapter): its
                # ticks start again, so this run ends and the next connection records a new one
                board = format_board(sample.board)
                raise DeviceRestarted(f"board {board}'s ticks went back to {sample.tick}")
            last = sample.tick
            recorder.offer(sample)  # the record of truth first, then the views
            self.samples += 1
        raise StreamEnded("the telemetry stream ended")

    async def _keep_time(self) -> None:
        client = self.client
        while True:
            if client.time_mode is TimeMode.LOCKSTEP:
                now = client.latest_tick if client.latest_tick is not None else await client.device_tick()
                await client.run_until_tick(now + LOCKSTEP_CHUNK_TICKS)
            else:
                await asyncio.sleep(HEARTBEAT_S)
                await client.device_tick()

    async def _registers(self) -> None:
        """What telemetry does not carry, for the boards whose tiles show it (module doc)."""
        client = self.client
        while True:
            await asyncio.sleep(REGISTERS_EVERY_S)
            for board in self.boards:
                key = format_board(board)
                mode, faults = self.hub.last_mode_and_faults(key)
                names: list[str] = []
                if mode == int(Mode.COMPLIANCE):
                    names += COMPLIANCE_REGISTERS
                if faults is not None and faults & int(FaultBit.OVERRUN):
                    names.append("MAX_TICK_LATENESS_US")
                if names:
                    values = await client.read(board, names)
                    self.hub.set_extra(key, {"registers": {**values, "read_at": time.time()}})


class StreamEnded(ConnectionError):
    """A stream of the session ended without the link saying why."""


class DeviceRestarted(ConnectionError):
    """A board's ticks went back while its link stayed open."""


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def default_boards(handle_boards: Sequence[int], fallback: int) -> tuple[int, ...]:
    """The boards to stream: the built-in emulator's, or ``fallback`` on a port."""
    return tuple(handle_boards) if handle_boards else (fallback,)
