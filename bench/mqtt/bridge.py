"""The ``pneumo-bench bridge`` service: stream boards' telemetry to MQTT and serve guarded commands.

Every record goes through a :class:`bench.recording.RunRecorder`: with a run database it is written there
first (the record of truth), then the MQTT view - a subscriber of the record stream that never waits -
gets it. A board is held only while a command's lease runs (docs/mqtt.md, "Leases"): the client keeps its
host watchdog fed for that long, so a board falls back to idle when its commander stops renewing, when
the bridge process dies, or when the lease lapses (then the bridge puts it idle). On a clean exit the
bridge stops (MODE idle) every board whose commands were enabled.

In lockstep device time (the built-in emulator at ``--speed max``) the bridge grants the ticks itself,
:data:`BRIDGE_LOCKSTEP_CHUNK_TICKS` at a time, as fast as the device runs them.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import aiomqtt

from bench.client import BoardClient, TelemetryStream
from bench.client.ownership import Claim
from bench.mqtt.backoff import BACKOFF_MAX_S, Backoff
from bench.mqtt.commands import MAX_LEASE_MS, STOP, CommandService, CommandStats
from bench.mqtt.publisher import QUEUE_MESSAGES, MqttPublisher, PublisherStats
from bench.mqtt.reads import READ, ReadService
from bench.mqtt.settings import MqttSettings, default_client_id
from bench.mqtt.sink import BATCH_SAMPLES, MqttSink
from bench.mqtt.topics import DEFAULT_BENCH_ID, QOS_CONTROL, TopicError, Topics, format_board
from bench.recording import RecordStream, RunRecorder
from bench.records import Gap, RunEvent, TelemetrySample, run_event
from bench.store import RunStore, SampleWriter, run_metadata
from protocol.constants import Mode, TimeMode

HEARTBEAT_S: float = 0.1
"""Period of the bridge's TICK read in real time: a link that went away shows within it."""

READY_WAIT_S: float = 5.0
"""How long the bridge waits for the broker's subscriptions before it says it is ready."""
BRIDGE_LOCKSTEP_CHUNK_TICKS: int = 10
"""Ticks the MQTT bridge grants at a time when the device runs in lockstep."""

TASK_END_TIMEOUT_S: float = 2.0
"""Longest wait for the bridge's own tasks to end once cancelled."""

BRIDGE_EXPERIMENT: str = "bridge"
"""Experiment name of a bridge session in the run database and in its MQTT events."""

COMMAND_OWNER: str = "mqtt commands"
"""The owner name under which the bridge holds a board for a command lease."""

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class BridgeOptions:
    """What the bridge streams and allows. ``boards`` are actuator addresses; commands are accepted only
    for ``enable_commands`` (a subset of ``boards``). ``until_tick``: stop once every board has streamed a
    sample at or past that device tick (None = until :func:`run_bridge`'s ``stop`` event)."""

    boards: tuple[int, ...]
    bench_id: str = DEFAULT_BENCH_ID
    enable_commands: frozenset[int] = frozenset()
    period_ticks: int = 1
    db_path: Path | None = None
    until_tick: int | None = None
    batch_samples: int = BATCH_SAMPLES
    queue_capacity: int = QUEUE_MESSAGES
    reconnect_max_s: float = BACKOFF_MAX_S
    max_lease_ms: int = MAX_LEASE_MS
    """Longest lease a command may ask for (commands hold their board only while their lease runs)."""

    def __post_init__(self) -> None:
        if not self.boards:
            raise ValueError("the bridge needs at least one board address")
        if len(set(self.boards)) != len(self.boards):
            raise ValueError(f"board addresses repeated: {', '.join(format_board(b) for b in self.boards)}")
        extra = sorted(set(self.enable_commands) - set(self.boards))
        if extra:
            raise ValueError(
                f"--enable-commands names {', '.join(format_board(b) for b in extra)}, which the bridge does "
                f"not stream (boards: {', '.join(format_board(b) for b in self.boards)})"
            )
        if self.period_ticks < 1:
            raise ValueError(f"telemetry period must be >= 1 tick, got {self.period_ticks}")


@dataclass(slots=True)
class BridgeReport:
    """What one bridge session did."""

    samples: dict[int, int] = field(default_factory=dict)
    link_lost: dict[int, int] = field(default_factory=dict)
    run_id: int | None = None
    db_path: Path | None = None
    status: str = "started"
    last_tick: int | None = None
    mqtt: PublisherStats | None = None
    commands: CommandStats | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "run_id": self.run_id,
            "db": str(self.db_path) if self.db_path else None,
            "last_tick": self.last_tick,
            "samples": {format_board(b): n for b, n in self.samples.items()},
            "link_lost": {format_board(b): n for b, n in self.link_lost.items()},
            "mqtt": self.mqtt.as_dict() if self.mqtt else None,
            "commands": None
            if self.commands is None
            else {
                "received": self.commands.received,
                "applied": self.commands.applied,
                "rejected": self.commands.rejected,
                "by_code": dict(self.commands.by_code),
            },
        }


def build_bridge_sink(
    client: BoardClient,
    settings: MqttSettings,
    options: BridgeOptions,
) -> tuple[MqttSink, CommandService, ReadService]:
    """The sink (publisher not started yet), the command service and the read service, wired together: the
    publisher subscribes to every board's command topics (restored after each reconnect; a read is one of
    them, answered whether or not commands are enabled) and replies through its own queue."""
    topics = Topics(options.bench_id)
    if settings.client_id is None:
        settings = settings.with_client_id(default_client_id(options.bench_id))
    publisher = MqttPublisher(
        settings, topics, capacity=options.queue_capacity, backoff=Backoff(max_s=options.reconnect_max_s)
    )
    sink = MqttSink(publisher, batch_samples=options.batch_samples)

    def on_applied(command: Any) -> None:
        sink.board_state(command.board, {"last_command": command.name})

    async def lapsed(claim: Claim) -> None:
        """A command lease ran out: the board is no longer held; it is put idle (its watchdog would trip
        it soon anyway, with a latched fault)."""
        sink.board_state(claim.board, {"lease": "lapsed"})
        try:
            await client.write(claim.board, {"MODE": float(Mode.IDLE)})
        except Exception as exc:
            log.warning("board %s: idle after the lapsed lease failed: %s", format_board(claim.board), exc)

    async def hold(board: int, lease_ms: int | None) -> None:
        if lease_ms is None:
            await client.release([board], COMMAND_OWNER)
            sink.board_state(board, {"lease": "released"})
        else:
            await client.claim([board], COMMAND_OWNER, lease_s=lease_ms / 1000.0, on_lapse=lapsed)
            sink.board_state(board, {"lease": "held", "lease_ms": lease_ms})

    service = CommandService(
        options.bench_id,
        options.enable_commands,
        options.boards,
        client.write,
        lambda topic, payload: publisher.publish(topic, payload, qos=QOS_CONTROL),
        topics.reply,
        on_applied=on_applied,
        holder=hold,
        reader=client.read,
        max_lease_ms=options.max_lease_ms,
    )

    reads = ReadService(
        options.bench_id,
        client.read_raw,
        lambda topic, payload: publisher.publish(topic, payload, qos=QOS_CONTROL),
        topics.reply,
        lambda: client.latest_tick,
    )

    def on_command(message: aiomqtt.Message) -> None:
        try:
            board, name = topics.parse_command(str(message.topic))
        except TopicError as exc:
            log.warning("ignoring message on %s: %s", message.topic, exc)
            return
        payload = message.payload if isinstance(message.payload, bytes) else str(message.payload).encode()
        if name == READ:
            reads.handle(board, payload)
        else:
            service.handle(board, name, payload)

    publisher.subscribe(topics.all_commands_filter, on_command)
    return sink, service, reads


async def run_bridge(
    client: BoardClient,
    settings: MqttSettings,
    options: BridgeOptions,
    *,
    stop: asyncio.Event | None = None,
    port_label: str = "",
    on_ready: Callable[[BridgeReport], None] | None = None,
) -> BridgeReport:
    """Run the bridge on an open client until ``stop`` is set or ``options.until_tick`` is reached.

    Board and link errors propagate (the run is then marked ``failed`` in the database, ``aborted`` on
    cancellation); the broker's state does not, unless it refuses this client for good (BrokerRefused:
    bad credentials are a mistake to report, not an outage to ride out).
    """
    stop = stop if stop is not None else asyncio.Event()
    report = BridgeReport(
        samples=dict.fromkeys(options.boards, 0), link_lost=dict.fromkeys(options.boards, 0)
    )
    boards_info: dict[int, dict[str, Any]] = {}
    for board in options.boards:
        identity = await client.identify(board)
        boards_info[board] = {"identity": identity.as_dict(), "registers": await client.snapshot(board)}

    sink, service, reads = build_bridge_sink(client, settings, options)
    await sink.start()
    service.start()
    reads.start()
    try:
        for board in options.boards:
            sink.board_meta(board, boards_info[board])
            sink.board_state(board, {"commands_enabled": board in options.enable_commands})
        start_tick = await client.device_tick()
        log_meta = {"mqtt": {"url": settings.redacted_url(), "bench_id": options.bench_id}}
        run_log = (
            _RunLog(None, _ViewsOnly(), None)
            if options.db_path is None
            else _RunLog.open(options.db_path, client, boards_info, port_label, start_tick, log_meta)
        )
        report.run_id = run_log.run_id
        report.db_path = options.db_path
        stream = RecordStream()
        stream.subscribe(sink.on_record, "mqtt")
        recorder = RunRecorder(
            run_log.writer, stream, period_ticks=options.period_ticks, tick_s=client.tick_s
        )
        await _stream(client, recorder, run_log, options, stop, report, on_ready, sink.publisher)
    finally:
        await reads.close()
        await service.close()
        report.commands = service.stats
        report.mqtt = await sink.close()
    return report


class _ViewsOnly:
    """The recorder's writer when the bridge keeps no run database: records go to the views only."""

    def add(self, sample: TelemetrySample) -> None:
        return None

    def add_gap(self, gap: Gap) -> None:
        return None

    def add_event(self, event: RunEvent) -> None:
        return None

    def close(self) -> None:
        return None


@dataclass(slots=True)
class _RunLog:
    """The bridge session's run in the run database (the record of truth), if it keeps one."""

    store: RunStore | None
    writer: SampleWriter | _ViewsOnly
    run_id: int | None

    @classmethod
    def open(
        cls,
        path: Path,
        client: BoardClient,
        boards_info: dict[int, dict[str, Any]],
        port_label: str,
        start_tick: int,
        extra: dict[str, Any],
    ) -> _RunLog:
        store = RunStore.create(path)
        meta = run_metadata(port=port_label or (client.url or ""), boards=boards_info, extra=extra)
        run_id = store.start_run(BRIDGE_EXPERIMENT, meta, tick_s=client.tick_s, start_tick=start_tick)
        return cls(store, SampleWriter(path, run_id, tick_s=client.tick_s, start_tick=start_tick), run_id)

    def close(self, status: str) -> None:
        try:
            self.writer.close()
        finally:
            if self.store is not None and self.run_id is not None:
                self.store.finish_run(self.run_id, status)
                self.store.close()


async def _stream(
    client: BoardClient,
    recorder: RunRecorder,
    run_log: _RunLog,
    options: BridgeOptions,
    stop: asyncio.Event,
    report: BridgeReport,
    on_ready: Callable[[BridgeReport], None] | None,
    publisher: MqttPublisher,
) -> None:
    """Configure the stream, pump every board's samples through the recorder (log first, then MQTT) and
    keep device time going, until ``stop`` or ``until_tick``; then stop the stream, idle the command boards,
    close the log."""
    streams = {board: client.telemetry(board) for board in options.boards}
    tasks: list[asyncio.Task[Any]] = []
    finished = asyncio.Event()
    event_fields: dict[str, Any] = {
        "experiment": BRIDGE_EXPERIMENT,
        "run": None if report.run_id is None else str(report.run_id),
        "boards": options.boards,
    }
    try:
        await client.configure_stream(options.period_ticks, list(options.boards))
        recorder.event(run_event("experiment_started", **event_fields))
        pumps = {
            asyncio.create_task(_pump(stream, recorder, report, options.until_tick), name=f"pump {b:#04x}")
            for b, stream in streams.items()
        }
        clock = asyncio.create_task(_keep_time(client, options.until_tick, finished), name="bridge time")
        tasks = [*pumps, clock]
        if on_ready is not None:
            # ready means a command published now is heard: the broker holds the command subscriptions
            # (a broker not reached within the wait is subscribed to when it is); the stream runs meanwhile
            await publisher.wait_connected(READY_WAIT_S)
            on_ready(report)
        waiter = asyncio.create_task(stop.wait(), name="bridge stop")
        refused = asyncio.create_task(publisher.wait_refused(), name="broker refusal")
        tasks = [*pumps, clock, waiter, refused]
        pending = set(pumps)
        while pending and not stop.is_set():
            done, _ = await asyncio.wait(
                {*pending, clock, waiter, refused}, return_when=asyncio.FIRST_COMPLETED
            )
            if refused in done:  # wrong credentials: the bridge cannot do its job, and says so
                raise refused.result()
            for task in done - {waiter}:
                if task.exception() is not None:
                    raise task.exception()  # type: ignore[misc]
            pending -= done
        # No planned end: stopping is how a bridge session completes. With one, stopping early aborts.
        report.status = "aborted" if options.until_tick is not None and pending else "completed"
    except (asyncio.CancelledError, KeyboardInterrupt):
        report.status = "aborted"
        raise
    except BaseException as exc:
        report.status = "failed"
        recorder.event(run_event("experiment_failed", error=f"{type(exc).__name__}: {exc}", **event_fields))
        raise
    finally:
        finished.set()
        await _end_tasks(tasks)
        await _shutdown_boards(client, options, streams)
        if report.status != "failed":
            detail = {"status": report.status, "samples": sum(report.samples.values())}
            recorder.event(run_event("experiment_finished", detail=detail, **event_fields))
        run_log.close(report.status)


async def _pump(
    stream: TelemetryStream, recorder: RunRecorder, report: BridgeReport, until_tick: int | None
) -> None:
    async for sample in stream:
        recorder.offer(sample)  # the record of truth first, then the views
        report.samples[sample.board] += 1
        if sample.gap is not None:
            report.link_lost[sample.board] += sample.gap.lost_samples
        report.last_tick = sample.tick if report.last_tick is None else max(report.last_tick, sample.tick)
        if until_tick is not None and sample.tick >= until_tick:
            return


async def _end_tasks(tasks: Sequence[asyncio.Task[Any]]) -> None:
    """Cancel and await ``tasks``. Python 3.11's ``asyncio.wait_for`` can swallow a cancellation that
    races with its result (fixed in 3.12), so the loops also watch a flag and the wait is bounded."""
    for task in tasks:
        task.cancel()
    if tasks:
        _, stuck = await asyncio.wait(tasks, timeout=TASK_END_TIMEOUT_S)
        for task in stuck:
            log.warning("task %s did not end after cancellation", task.get_name())


async def _keep_time(client: BoardClient, until_tick: int | None, finished: asyncio.Event) -> None:
    """Grant ticks (lockstep) or watch the link (real time) until ``finished`` is set; held boards are fed
    by the client meanwhile."""
    while not finished.is_set():
        if client.time_mode is TimeMode.LOCKSTEP:
            now = client.latest_tick if client.latest_tick is not None else await client.device_tick()
            target = now + BRIDGE_LOCKSTEP_CHUNK_TICKS
            if until_tick is not None:
                target = min(target, until_tick + 1)
            if target > now:
                await client.run_until_tick(target)
            else:
                await asyncio.sleep(HEARTBEAT_S)
                await client.device_tick()
        else:
            await asyncio.sleep(HEARTBEAT_S)
            await client.device_tick()


async def _shutdown_boards(
    client: BoardClient, options: BridgeOptions, streams: dict[int, TelemetryStream]
) -> None:
    """Stop the stream and put command-enabled boards idle; a link already gone is not an error here."""
    for stream in streams.values():
        stream.close()
    with contextlib.suppress(Exception):
        await client.configure_stream(0, [])
    for board in sorted(options.enable_commands):
        try:
            await client.write(board, {"MODE": float(Mode.IDLE)})
        except Exception as exc:
            log.warning("could not %s board %s at exit: %s", STOP, format_board(board), exc)


def parse_board_list(text: str) -> frozenset[int]:
    """``"0x10,0x11"`` -> {16, 17}; decimal accepted; empty string -> empty set."""
    result: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            value = int(part, 0)
        except ValueError:
            raise ValueError(f"not a board address: {part!r} (use e.g. 0x10)") from None
        format_board(value)  # range check with its error
        result.add(value)
    return frozenset(result)
