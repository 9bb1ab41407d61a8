"""The publisher: a non-blocking ``publish()`` for producers, and one task that talks to the broker.

Producers (the bench's telemetry loop, a campaign, the command service) call :meth:`MqttPublisher.publish`,
which only puts the message into the bounded :class:`~bench.mqtt.outqueue.OutgoingQueue` (dropping the
oldest telemetry when full) and returns: the producer never awaits the broker. One task owns the
connection (:func:`bench.mqtt.connection.run_connection`); after every (re)connect it

1. publishes ``online`` on the availability topic (retained; the last will says ``offline``),
2. restores every subscription registered with :meth:`MqttPublisher.subscribe`,
3. re-sends the newest value of every retained topic (a broker restarted without persistence has lost
   them),

then sends the queue in order and dispatches incoming messages to their handlers, until the connection
fails (reconnect with backoff) or :meth:`MqttPublisher.close` drains the queue, publishes ``offline`` and
disconnects cleanly.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Awaitable, Callable
from dataclasses import asdict, dataclass
from typing import TypeVar

import aiomqtt

from bench.mqtt.backoff import Backoff
from bench.mqtt.connection import (
    BROKER_TIMEOUT_S,
    KEEPALIVE_S,
    BrokerRefused,
    ConnectionStats,
    last_will,
    run_connection,
)
from bench.mqtt.outqueue import Outgoing, OutgoingQueue
from bench.mqtt.payloads import encode_stats
from bench.mqtt.settings import MqttSettings
from bench.mqtt.topics import AVAILABILITY_OFFLINE, AVAILABILITY_ONLINE, QOS_CONTROL, Topics

T = TypeVar("T")

QUEUE_MESSAGES: int = 2000
"""Capacity of the outgoing queue in messages (8 boards x 10 batches/s = 25 s of telemetry). When full, the
oldest telemetry batch is dropped (counted); other messages are dropped only when no telemetry is queued."""

STATS_INTERVAL_S: float = 1.0
"""How often the publisher's counters are published (retained) on the bench's stats topic."""

CLOSE_FLUSH_TIMEOUT_S: float = 2.0
"""On close, how long the publisher may keep sending what is queued before it gives up (counted)."""

log = logging.getLogger(__name__)

MessageHandler = Callable[[aiomqtt.Message], None]
"""Called on the event loop for each incoming message of a subscription; must not block."""


@dataclass(frozen=True, slots=True)
class PublisherStats:
    """The publisher's counters. Telemetry losses on the MQTT side are ``dropped_batches`` (and the
    samples they held, ``dropped_samples``) plus whatever was still queued at close (``unsent_at_close``)."""

    connected: bool
    connects: int
    reconnects: int
    connection_failures: int
    last_error: str | None
    published: int
    queued: int
    enqueued: int
    dropped_batches: int
    dropped_samples: int
    dropped_other: int
    superseded: int
    unsent_at_close: int

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


class MqttPublisher:
    """See the module docstring. Create and :meth:`start` inside the running event loop."""

    def __init__(
        self,
        settings: MqttSettings,
        topics: Topics,
        *,
        capacity: int = QUEUE_MESSAGES,
        stats_interval_s: float = STATS_INTERVAL_S,
        keepalive_s: int = KEEPALIVE_S,
        timeout_s: float = BROKER_TIMEOUT_S,
        backoff: Backoff | None = None,
    ) -> None:
        self.settings = settings
        self.topics = topics
        self._queue = OutgoingQueue(capacity)
        self._retained: dict[str, Outgoing] = {}
        self._handlers: dict[str, MessageHandler] = {}
        self._stats_interval_s = stats_interval_s
        self._keepalive_s = keepalive_s
        self._timeout_s = timeout_s
        self._backoff = backoff if backoff is not None else Backoff()
        self._connection = ConnectionStats()
        self._published = 0
        self._unsent_at_close = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: int | None = None
        self._wake: asyncio.Event | None = None
        self._stop: asyncio.Event | None = None
        self._connected: asyncio.Event | None = None
        self._closing = False
        self._flush_deadline = 0.0
        self._tasks: list[asyncio.Task[object]] = []

    # -- producer side (never blocks, any thread) ----------------------------------------------------

    def publish(
        self, topic: str, payload: bytes, *, qos: int = QOS_CONTROL, retain: bool = False, samples: int = 0
    ) -> None:
        """Queue one message. ``samples`` > 0 marks a telemetry batch (the first to be dropped when the
        queue is full). A retained message also becomes the topic's value re-sent after a reconnect."""
        message = Outgoing(topic, payload, qos, retain, samples)
        if retain:
            self._retained[topic] = message
        self._queue.put(message)
        self._notify()

    def subscribe(self, topic_filter: str, handler: MessageHandler) -> None:
        """Register a subscription (before :meth:`start`); it is restored after every reconnect."""
        if self._tasks:
            raise RuntimeError("subscribe before start(): subscriptions are made on every (re)connect")
        self._handlers[topic_filter] = handler

    def stats(self) -> PublisherStats:
        q = self._queue.stats()
        c = self._connection
        return PublisherStats(
            connected=c.connected,
            connects=c.connects,
            reconnects=c.reconnects,
            connection_failures=c.failures,
            last_error=c.last_error,
            published=self._published,
            queued=q.queued,
            enqueued=q.enqueued,
            dropped_batches=q.dropped_batches,
            dropped_samples=q.dropped_samples,
            dropped_other=q.dropped_other,
            superseded=q.superseded,
            unsent_at_close=self._unsent_at_close,
        )

    # -- lifecycle -----------------------------------------------------------------------------------

    async def start(self) -> None:
        """Start the connection task (returns at once; the broker may be down)."""
        if self._tasks:
            return
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        self._wake = asyncio.Event()
        self._stop = asyncio.Event()
        self._connected = asyncio.Event()
        self._tasks = [
            self._loop.create_task(self._run(), name="mqtt-connection"),
            self._loop.create_task(self._stats_loop(), name="mqtt-stats"),
        ]

    @property
    def refused(self) -> BrokerRefused | None:
        """Why the connection loop gave up (the broker refused this client), or None while it runs."""
        if not self._tasks:
            return None
        task = self._tasks[0]
        if task.done() and not task.cancelled() and isinstance(task.exception(), BrokerRefused):
            return task.exception()  # type: ignore[return-value]
        return None

    async def wait_refused(self) -> BrokerRefused:
        """Until the broker has refused this client for good (never returns while it accepts or is down)."""
        if not self._tasks:
            raise RuntimeError("publisher not started")
        task = self._tasks[0]
        with contextlib.suppress(Exception):
            await asyncio.shield(task)
        refused = self.refused
        if refused is None:
            await asyncio.Event().wait()  # the loop ended without a refusal (closing): nothing to report
        assert refused is not None
        return refused

    async def unless_refused(self, work: Awaitable[T]) -> T:
        """``work``'s result, unless the broker refuses this client for good first: then ``work`` is
        cancelled, waited for, and :class:`BrokerRefused` raised. A producer whose output is only worth
        having with its MQTT view (a campaign run with ``--mqtt``) stops at wrong credentials this way."""
        task = asyncio.ensure_future(work)
        refused = asyncio.ensure_future(self.wait_refused())
        try:
            await asyncio.wait({task, refused}, return_when=asyncio.FIRST_COMPLETED)
        except BaseException:  # cancelled (Ctrl-C): the work ends its own way first
            task.cancel()
            await asyncio.wait({task})
            raise
        finally:
            if not refused.done():
                refused.cancel()
        if not task.done():
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            raise refused.result()
        return task.result()

    async def wait_connected(self, timeout_s: float) -> bool:
        """True once connected (for tools and tests; producers never need to wait)."""
        if self._connected is None:
            raise RuntimeError("publisher not started")
        try:
            await asyncio.wait_for(self._connected.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    async def close(self, flush_timeout_s: float = CLOSE_FLUSH_TIMEOUT_S) -> PublisherStats:
        """Send what is queued (for at most ``flush_timeout_s`` if connected), publish ``offline``, and
        disconnect cleanly. What could not be sent is counted in ``unsent_at_close``."""
        if not self._tasks or self._closing:
            return self.stats()
        self._closing = True
        self._flush_deadline = time.monotonic() + flush_timeout_s
        self._publish_stats()
        assert self._stop is not None
        self._stop.set()
        self._notify()
        run_task, stats_task = self._tasks
        stats_task.cancel()
        grace = flush_timeout_s + 2 * self._timeout_s
        try:
            await asyncio.wait_for(asyncio.shield(run_task), grace)
        except TimeoutError:
            run_task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await asyncio.gather(run_task, stats_task, return_exceptions=True)
        self._unsent_at_close = len(self._queue)
        final = self.stats()
        log.info("MQTT publisher closed: %s", final)
        return final

    # -- the connection task -------------------------------------------------------------------------

    def _notify(self) -> None:
        if self._wake is None or self._loop is None:
            return
        if threading.get_ident() == self._loop_thread:
            self._wake.set()
        else:
            self._loop.call_soon_threadsafe(self._wake.set)

    async def _run(self) -> None:
        assert self._stop is not None
        await run_connection(
            self.settings,
            last_will(self.topics.availability),
            self._session,
            self._stop,
            stats=self._connection,
            backoff=self._backoff,
            keepalive_s=self._keepalive_s,
            timeout_s=self._timeout_s,
        )

    async def _session(self, client: aiomqtt.Client) -> None:
        assert self._connected is not None
        await client.publish(self.topics.availability, AVAILABILITY_ONLINE, qos=QOS_CONTROL, retain=True)
        for topic_filter in self._handlers:
            await client.subscribe(topic_filter, qos=QOS_CONTROL)
        if self._connection.connects > 1:
            for message in list(self._retained.values()):
                self._queue.put(message)
        self._connected.set()
        over = asyncio.Event()
        sender = asyncio.create_task(self._send(client, over), name="mqtt-send")
        receiver = asyncio.create_task(self._receive(client), name="mqtt-receive")
        try:
            done, _ = await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            self._connected.clear()
            over.set()
            self._notify()
            for task in (sender, receiver):
                task.cancel()
            # Bounded: aiomqtt waits with asyncio.wait_for, which in Python 3.11 can swallow a cancellation
            # racing with its result; the sender then sees ``over`` and stops by itself.
            await asyncio.wait((sender, receiver), timeout=2 * self._timeout_s)
        for task in done:
            if not task.cancelled() and task.exception() is not None:
                raise task.exception()  # type: ignore[misc]
        if sender not in done:
            raise aiomqtt.MqttError("the broker closed the connection")

    async def _send(self, client: aiomqtt.Client, over: asyncio.Event) -> None:
        """Publish the queue in order; return (after ``offline``) when closing and drained or past the
        flush deadline. A message whose publish fails is put back at the front."""
        assert self._wake is not None
        while not over.is_set():
            if self._closing and time.monotonic() >= self._flush_deadline:
                break
            message = self._queue.get_nowait()
            if message is None:
                if self._closing:
                    break
                self._wake.clear()
                message = self._queue.get_nowait()
                if message is None:
                    await self._wake.wait()
                    continue
            try:
                await client.publish(message.topic, message.payload, qos=message.qos, retain=message.retain)
            except BaseException:
                self._queue.put_back(message)
                raise
            self._published += 1
        if over.is_set():
            return
        await client.publish(self.topics.availability, AVAILABILITY_OFFLINE, qos=QOS_CONTROL, retain=True)

    async def _receive(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            for topic_filter, handler in self._handlers.items():
                if message.topic.matches(topic_filter):
                    try:
                        handler(message)
                    except Exception:
                        log.exception("MQTT handler for %s failed on %s", topic_filter, message.topic)

    async def _stats_loop(self) -> None:
        while True:
            self._publish_stats()
            await asyncio.sleep(self._stats_interval_s)

    def _publish_stats(self) -> None:
        body = self.stats().as_dict()
        body["time"] = time.time()
        self.publish(
            self.topics.stats, encode_stats(self.topics.bench_id, body), qos=QOS_CONTROL, retain=True
        )
