"""The dashboard's own boards: it streams them itself, through the record stream, into a run database.

Exactly the path of every other recording (:mod:`bench.recording`): each sample goes to a
:class:`bench.recording.RunRecorder`, which writes it to the session's run database first and then hands
it to the stream's views, the dashboard's hub among them. The database (``--db``, or a temporary one for
the session) is what a page that was away longer than the hub's buffer is filled from
(:class:`StoreBackfill`). Device time is kept going as the MQTT bridge does: a TICK read every 100 ms in
real time (a link that went away shows within it), credit grants in lockstep.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import shutil
import sqlite3
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from bench.client import BoardClient, TelemetryStream
from bench.dashboard.decimate import bucket_sql, sql_rows_to_buckets
from bench.dashboard.hub import DashboardHub
from bench.mqtt.topics import format_board, parse_board
from bench.recording import RecordStream, RunRecorder
from bench.records import run_event
from bench.store import RunStore, SampleWriter, run_metadata
from protocol.constants import TimeMode

EXPERIMENT: Final = "dashboard"
"""Experiment name of a dashboard session in its run database and events."""
HEARTBEAT_S: Final = 0.1
LOCKSTEP_CHUNK_TICKS: Final = 10

log = logging.getLogger(__name__)


class StoreBackfill:
    """Buckets of the session's run database (read in a worker thread, its own read-only connection)."""

    def __init__(self, path: Path, run_id: int) -> None:
        self.path = path
        self.run_id = run_id

    def buckets(self, key: str, bucket_ticks: int, first_tick: int, end_tick: int) -> list[list[float]]:
        board = parse_board(key.rsplit("/", 1)[-1])
        conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=5.0)
        try:
            params = {"run": self.run_id, "board": board, "t0": first_tick, "t1": end_tick}
            rows = conn.execute(bucket_sql(bucket_ticks), params).fetchall()
        finally:
            conn.close()
        return sql_rows_to_buckets(rows)


@dataclass
class EmbeddedSource:
    """Streams ``boards`` of ``client`` into ``hub`` (and the run database) until :meth:`run` is stopped."""

    client: BoardClient
    hub: DashboardHub
    boards: tuple[int, ...]
    period_ticks: int = 1
    db_path: Path | None = None
    port_label: str = ""
    stream: RecordStream = field(default_factory=RecordStream)
    samples: int = 0
    status: str = "started"
    _tmpdir: Path | None = None

    async def run(self, stop: asyncio.Event, ready: asyncio.Event | None = None) -> str:
        """Record and publish until ``stop`` is set; returns the run's final status. A link or board error
        propagates (the run is then ``failed``)."""
        client = self.client
        info: dict[int, dict[str, Any]] = {}
        for board in self.boards:
            info[board] = {
                "identity": (await client.identify(board)).as_dict(),
                "registers": await client.snapshot(board),
            }
        path = self.db_path
        if path is None:
            self._tmpdir = Path(tempfile.mkdtemp(prefix="pneumo-dashboard-"))
            path = self._tmpdir / "session.db"
        start_tick = await client.device_tick()
        store = RunStore.create(path)
        meta = run_metadata(port=self.port_label or (client.url or ""), boards=info)
        run_id = store.start_run(EXPERIMENT, meta, tick_s=client.tick_s, start_tick=start_tick)
        writer = SampleWriter(path, run_id, tick_s=client.tick_s, start_tick=start_tick)
        self.hub.backfill = StoreBackfill(path, run_id)
        self.stream.subscribe(self.hub.on_record, "dashboard")
        recorder = RunRecorder(writer, self.stream, period_ticks=self.period_ticks, tick_s=client.tick_s)
        streams = {board: client.telemetry(board) for board in self.boards}
        fields: dict[str, Any] = {"experiment": EXPERIMENT, "run": str(run_id), "boards": self.boards}
        tasks: list[asyncio.Task[Any]] = []
        self.hub.status = {
            "source": self.port_label or "board",
            "boards": [format_board(b) for b in self.boards],
            "db": str(self.db_path) if self.db_path else None,
        }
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
            waiter = asyncio.create_task(stop.wait(), name="dashboard stop")
            done, _ = await asyncio.wait({*tasks, waiter}, return_when=asyncio.FIRST_COMPLETED)
            waiter.cancel()
            for task in done - {waiter}:
                if task.exception() is not None:
                    raise task.exception()  # type: ignore[misc]
            self.status = "completed"
        except (asyncio.CancelledError, KeyboardInterrupt):
            self.status = "aborted"
            raise
        except BaseException as exc:
            self.status = "failed"
            self.hub.status = {**self.hub.status, "error": f"{type(exc).__name__}: {exc}"}
            recorder.event(run_event("experiment_failed", error=f"{type(exc).__name__}: {exc}", **fields))
            raise
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            for telemetry in streams.values():
                telemetry.close()
            with contextlib.suppress(Exception):
                await client.configure_stream(0, [])
            if self.status != "failed":
                recorder.event(
                    run_event(
                        "experiment_finished",
                        detail={"status": self.status, "samples": self.samples},
                        **fields,
                    )
                )
            try:
                writer.close()
            finally:
                store.finish_run(run_id, self.status)
                store.close()
        return self.status

    def cleanup(self) -> None:
        """Remove the temporary run database, if the session made one."""
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    async def _pump(self, telemetry: TelemetryStream, recorder: RunRecorder) -> None:
        async for sample in telemetry:
            recorder.offer(sample)  # the record of truth first, then the views
            self.samples += 1

    async def _keep_time(self) -> None:
        client = self.client
        while True:
            if client.time_mode is TimeMode.LOCKSTEP:
                now = client.latest_tick if client.latest_tick is not None else await client.device_tick()
                await client.run_until_tick(now + LOCKSTEP_CHUNK_TICKS)
            else:
                await asyncio.sleep(HEARTBEAT_S)
                await client.device_tick()


def default_boards(handle_boards: Sequence[int], fallback: int) -> tuple[int, ...]:
    """The boards to stream: the built-in emulator's, or ``fallback`` on a port."""
    return tuple(handle_boards) if handle_boards else (fallback,)
