"""Recording what a board streams while a procedure runs that records nothing itself (valve calibration).

``async with recorded_telemetry(client, board, db, stream, ...)``: one run in a new run database, fed by a
telemetry consumer of its own, every sample through a :class:`bench.recording.RunRecorder` - the store
first, then the stream's views (a live dashboard, MQTT) - with an ``experiment_started`` event before and
``experiment_finished`` (or ``experiment_failed`` with the error) after. The procedure configures the stream
as it needs (calibration streams its board every tick); this consumer takes whatever arrives. The run's
status tells how the block ended: ``completed``, ``failed`` (an exception, which propagates) or ``aborted``
(cancelled).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from bench.client import BoardClient, TelemetryStream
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


@contextlib.asynccontextmanager
async def recorded_telemetry(
    client: BoardClient,
    board: int,
    db_path: Path,
    stream: RecordStream | None,
    *,
    experiment: str,
    campaign: str | None = None,
    run_key: str | None = None,
    column: str | None = None,
    extra: dict[str, Any] | None = None,
) -> AsyncIterator[RunRecorder]:
    """Record ``board``'s telemetry into a new database at ``db_path`` for the duration of the block (module
    doc); yields the recorder (its ``counts`` say what was recorded)."""
    meta = run_metadata(
        port=client.url or "",
        boards={board: {"identity": (await client.identify(board)).as_dict()}},
        extra={
            "run": {"key": run_key, "experiment": experiment, "kind": experiment, "column": column},
            **(extra or {}),
        },
    )
    start = await client.device_tick()
    db_path.parent.mkdir(parents=True, exist_ok=True)
    store = RunStore.create(db_path)
    run_id = store.start_run(experiment, meta, tick_s=client.tick_s, start_tick=start)
    writer = SampleWriter(db_path, run_id, tick_s=client.tick_s, start_tick=start)
    recorder = RunRecorder(writer, stream, start_tick=start, tick_s=client.tick_s)
    labels = {"campaign": campaign, "experiment": experiment, "run": run_key, "boards": (board,)}
    telemetry = client.telemetry(board)
    pump = asyncio.create_task(_pump(telemetry, recorder), name=f"recording {experiment}")
    recorder.event(run_event("experiment_started", **labels))
    status = RUN_STATUS_FAILED
    try:
        yield recorder
        status = RUN_STATUS_COMPLETED
    except (asyncio.CancelledError, KeyboardInterrupt):
        status = RUN_STATUS_ABORTED
        raise
    except BaseException as exc:
        error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        recorder.event(run_event("experiment_failed", error=error, **labels))
        raise
    finally:
        pump.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await pump
        while (sample := telemetry.get_nowait()) is not None:  # what arrived before the end is recorded
            recorder.offer(sample)
        telemetry.close()
        if status != RUN_STATUS_FAILED:
            detail = {"status": status, "samples": recorder.counts.samples}
            recorder.event(run_event("experiment_finished", detail=detail, **labels))
        try:
            writer.close()
        finally:
            store.finish_run(run_id, status)
            store.close()


async def _pump(telemetry: TelemetryStream, recorder: RunRecorder) -> None:
    async for sample in telemetry:
        recorder.offer(sample)
