"""The dashboard fed from MQTT: every board of every bench under ``pneumo/v1/+/+/...``, campaigns included.

Telemetry batches (QoS 0) are decoded with the MQTT view's own decoder (:func:`bench.mqtt.payloads.
decode_telemetry`) and go to the hub as samples of board ``<bench>/<board>``; a batch's ``lost_samples``
(losses on the bench's serial link) becomes a link gap before its first sample. Samples lost between the
bench and this subscriber - a jump in ``batch_seq``, QoS 0 - were never recorded here: they are drawn as
an ``unrecorded`` gap and counted. Retained state and availability are shown beside each board, events in
the page's header. A broker that is away costs reconnects (capped backoff), never an error.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from dataclasses import dataclass, field
from typing import Any, Final

import aiomqtt

from bench.dashboard.hub import DashboardHub, board_key
from bench.mqtt.backoff import Backoff
from bench.mqtt.payloads import PayloadError, decode_telemetry
from bench.mqtt.settings import MqttSettings
from bench.mqtt.topics import TopicError, parse_board

ROOT: Final = "pneumo/v1"
FILTERS: Final[tuple[tuple[str, int], ...]] = (
    (f"{ROOT}/+/+/telemetry", 0),
    (f"{ROOT}/+/+/state", 1),
    (f"{ROOT}/+/events", 1),
    (f"{ROOT}/+/availability", 1),
)
KEEPALIVE_S: Final = 10

log = logging.getLogger(__name__)


@dataclass
class _Board:
    next_batch: int | None = None
    last_tick: int | None = None


@dataclass
class MqttSource:
    """Subscribes to every bench's topics and feeds ``hub`` until :meth:`run` is stopped."""

    settings: MqttSettings
    hub: DashboardHub
    backoff: Backoff = field(default_factory=Backoff)
    messages: int = 0
    bad_messages: int = 0
    connects: int = 0
    _boards: dict[str, _Board] = field(default_factory=dict)
    _online: dict[str, bool] = field(default_factory=dict)

    async def run(self, stop: asyncio.Event) -> None:
        self.hub.status = {"source": f"MQTT {self.settings.redacted_url()}", "connected": False}
        while not stop.is_set():
            try:
                async with aiomqtt.Client(**self.settings.client_kwargs(), keepalive=KEEPALIVE_S) as client:
                    for topic, qos in FILTERS:
                        await client.subscribe(topic, qos=qos)
                    self.connects += 1
                    self.backoff.reset()
                    self.hub.status = {**self.hub.status, "connected": True, "error": None}
                    self.hub.link_up()
                    reader = asyncio.ensure_future(self._read(client))
                    waiter = asyncio.ensure_future(stop.wait())
                    done, _ = await asyncio.wait({reader, waiter}, return_when=asyncio.FIRST_COMPLETED)
                    for task in (reader, waiter):
                        task.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await reader
                    if reader in done and reader.exception() is not None:
                        raise reader.exception()  # type: ignore[misc]
            except (aiomqtt.MqttError, OSError) as exc:
                first = self.backoff.attempt == 0  # warn once per outage, not at every retry
                delay = self.backoff.next_delay()
                self.hub.status = {**self.hub.status, "connected": False, "error": f"broker: {exc}"}
                # what the benches published meanwhile is counted from their batch numbers, not as an outage
                retry_at = time.time() + delay
                self.hub.link_down(
                    f"MQTT broker: {exc}", attempt=self.backoff.attempt, retry_at=retry_at, outage=False
                )
                level = logging.WARNING if first else logging.DEBUG
                log.log(level, "MQTT broker %s: %s; retrying", self.settings.redacted_url(), exc)
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), delay)

    async def _read(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            payload = message.payload if isinstance(message.payload, bytes) else str(message.payload).encode()
            self.handle(str(message.topic), payload, time.time())

    def handle(self, topic: str, payload: bytes, rx_s: float) -> None:
        """One message (public for tests: no broker needed to check what a payload does)."""
        self.messages += 1
        parts = topic.split("/")
        try:
            if len(parts) == 5 and parts[4] == "telemetry":
                self._telemetry(parts[2], payload, rx_s)
            elif len(parts) == 5 and parts[4] == "state":
                self._state(parts[2], parse_board(parts[3]), payload)
            elif len(parts) == 4 and parts[3] == "events":
                body = json.loads(payload)
                if isinstance(body, dict):
                    self.hub.add_event(body)
            elif len(parts) == 4 and parts[3] == "availability":
                self._online[parts[2]] = payload == b"online"
                for key in self.hub.board_keys():
                    if key.startswith(f"{parts[2]}/"):
                        self.hub.set_extra(key, {"bench_online": self._online[parts[2]]})
        except (PayloadError, TopicError, ValueError) as exc:
            self.bad_messages += 1
            if self.bad_messages <= 5:
                log.warning("ignoring a message on %s: %s", topic, exc)

    def _telemetry(self, bench: str, payload: bytes, rx_s: float) -> None:
        batch = decode_telemetry(payload)
        if not batch.samples:
            return
        key = board_key(batch.board, bench)
        board = self._boards.setdefault(key, _Board())
        first = batch.samples[0].tick
        if board.last_tick is not None and first <= board.last_tick:
            board.next_batch = None  # the bench restarted (its ticks and batch numbers start again)
        if (
            board.next_batch is not None
            and batch.batch_seq > board.next_batch
            and board.last_tick is not None
        ):
            # whole batches lost between the bench and here: their ticks were never recorded here
            known_lost = batch.lost_samples
            missing = first - board.last_tick - 1 - known_lost
            if missing > 0:
                self.hub.add_unrecorded(key, board.last_tick + 1, first - 1 - known_lost, missing)
        for index, sample in enumerate(batch.samples):
            if index == 0 and batch.lost_samples:
                gap_end = sample.tick - 1
                self.hub.add_gap(key, gap_end - batch.lost_samples + 1, gap_end, batch.lost_samples)
            self.hub.add_sample(key, sample, rx_s)
        board.next_batch = batch.batch_seq + 1
        board.last_tick = batch.samples[-1].tick

    def _state(self, bench: str, board: int, payload: bytes) -> None:
        body: Any = json.loads(payload)
        if not isinstance(body, dict):
            raise PayloadError("state must be a JSON object")
        facts = {k: body[k] for k in ("commands_enabled", "lease", "last_command") if k in body}
        if facts:
            self.hub.set_extra(board_key(board, bench), facts)
