"""A real MQTT broker for the MQTT tests: mosquitto on a free loopback port (no mocked client).

``mqtt_broker`` (session): one broker shared by the tests that only publish and subscribe.
``restartable_broker`` (function): a broker of the test's own that it may kill (SIGKILL) and restart on
the same port.

mosquitto is required (CI installs it with apt-get): without it the tests fail with a message saying what to
install - they are never skipped, and no other broker stands in for it. ``Broker(users=...)`` starts one that
refuses anonymous clients and knows those users (``mosquitto_passwd``).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator
from pathlib import Path

import aiomqtt
import pytest
from helpers.broker import (
    LOOPBACK,
    Broker,
    free_port,
)


@pytest.fixture(scope="session")
def mqtt_broker(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Broker]:
    """One broker for the whole session."""
    broker = Broker(tmp_path_factory.mktemp("mqtt-broker"))
    broker.start()
    try:
        yield broker
    finally:
        broker.stop()


@pytest.fixture
def restartable_broker(tmp_path: Path) -> Iterator[Broker]:
    """A broker of this test's own, free to kill and restart."""
    broker = Broker(tmp_path)
    broker.start()
    try:
        yield broker
    finally:
        broker.stop()


class TcpProxy:
    """A TCP forwarder in front of a real broker, so a test can make the broker unreachable from the
    bench only (``stop``) while its own subscriber stays connected to the broker itself, and reachable again
    (``start``). It forwards bytes unchanged: the MQTT client and broker are both real."""

    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self.port = free_port()
        self._server: asyncio.base_events.Server | None = None
        self._writers: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self.connections = 0

    @property
    def url(self) -> str:
        return f"mqtt://{LOOPBACK}:{self.port}"

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._handle, LOOPBACK, self.port, reuse_address=True)

    async def stop(self) -> None:
        """Refuse new connections and reset the open ones (as a broker that went away)."""
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
            self._server = None
        for writer in list(self._writers):
            writer.transport.abort()
        self._writers.clear()
        for task in list(self._tasks):
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection(LOOPBACK, self.target_port)
        except OSError:
            writer.transport.abort()
            return
        self.connections += 1
        self._writers.update((writer, up_writer))
        for src, dst in ((reader, up_writer), (up_reader, writer)):
            task = asyncio.get_running_loop().create_task(self._pump(src, dst))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

    async def _pump(self, src: asyncio.StreamReader, dst: asyncio.StreamWriter) -> None:
        try:
            while data := await src.read(65536):
                dst.write(data)
                await dst.drain()
        except (OSError, asyncio.IncompleteReadError):
            pass
        finally:
            dst.transport.abort()


@pytest.fixture
async def tcp_proxy(mqtt_broker: Broker) -> AsyncIterator[TcpProxy]:
    """A stopped proxy to the session broker; ``await tcp_proxy.start()`` makes it reachable."""
    proxy = TcpProxy(mqtt_broker.port)
    try:
        yield proxy
    finally:
        await proxy.stop()


class Collector:
    """A plain aiomqtt subscriber that records every message of its filters (topic, payload, retain)."""

    def __init__(self, client: aiomqtt.Client) -> None:
        self.client = client
        self.messages: list[tuple[str, bytes, bool]] = []
        self._changed = asyncio.Event()
        self._task: asyncio.Task[None] | None = None

    async def _run(self) -> None:
        async for message in self.client.messages:
            payload = message.payload if isinstance(message.payload, bytes) else str(message.payload).encode()
            self.messages.append((str(message.topic), payload, bool(message.retain)))
            self._changed.set()

    def on(self, suffix: str) -> list[bytes]:
        return [p for t, p, _ in self.messages if t.endswith(suffix)]

    async def wait_for(self, predicate: Callable[[], bool], timeout_s: float = 10.0, what: str = "") -> None:
        """Wait until ``predicate()`` holds (checked at every message)."""
        async with asyncio.timeout(timeout_s):
            while not predicate():
                self._changed.clear()
                if predicate():
                    return
                try:
                    await asyncio.wait_for(self._changed.wait(), 0.5)
                except TimeoutError:
                    continue
        assert predicate(), what


@pytest.fixture
async def collector(mqtt_broker: Broker) -> AsyncIterator[Callable[..., Awaitable[Collector]]]:
    """``await collector("pneumo/v1/x/#")``: a subscriber on the session broker, subscribed when returned."""
    stack = contextlib.AsyncExitStack()
    tasks: list[asyncio.Task[None]] = []

    async def make(*filters: str, port: int | None = None) -> Collector:
        client = aiomqtt.Client(LOOPBACK, port or mqtt_broker.port)
        await stack.enter_async_context(client)
        c = Collector(client)
        for f in filters:
            await client.subscribe(f, qos=1)
        c._task = asyncio.get_running_loop().create_task(c._run())
        tasks.append(c._task)
        return c

    try:
        yield make
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        with contextlib.suppress(Exception):
            await stack.aclose()
