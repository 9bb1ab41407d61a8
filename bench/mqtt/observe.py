"""Watching a bench through its MQTT fan-out: ``monitor --mqtt`` and ``get --mqtt``.

A real serial port has one opener. While a ``pneumo-bench bridge`` (or a campaign run with ``--mqtt``)
holds it, other programs observe through the broker: the telemetry topic of the board, and reads the bridge
answers on ``cmd/read`` (:mod:`bench.mqtt.reads`). Nothing here commands.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import secrets
from collections.abc import AsyncIterator, Sequence
from typing import TYPE_CHECKING, Any

import aiomqtt

from bench.mqtt.payloads import PayloadError, TelemetryBatch, decode_telemetry, loads_object
from bench.mqtt.reads import READ
from bench.mqtt.topics import Topics

if TYPE_CHECKING:
    from bench.mqtt.settings import MqttSettings

OBSERVER_CLIENT_PREFIX = "pneumo-observer"


class MqttObserveError(Exception):
    """The broker or the bridge could not give what was asked; ``exit_code`` as the README's table."""

    def __init__(self, message: str, exit_code: int = 1) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _client(settings: MqttSettings) -> Any:
    kwargs = settings.client_kwargs()
    kwargs["identifier"] = f"{OBSERVER_CLIENT_PREFIX}-{os.getpid()}-{secrets.token_hex(3)}"
    return aiomqtt.Client(**kwargs, timeout=5.0)


async def read_through_bridge(
    settings: MqttSettings, bench_id: str, board: int, names: Sequence[str], timeout_s: float
) -> dict[str, Any]:
    """Ask the bridge of ``bench_id`` to read ``names`` of ``board``; its answer (``values``, ``raw``,
    ``units``, ``tick``). :class:`MqttObserveError` when the broker cannot be reached, no bridge answers
    in ``timeout_s`` or the bridge refuses the read."""

    topics = Topics(bench_id)
    ident = secrets.token_hex(6)
    try:
        async with _client(settings) as client:
            await client.subscribe(topics.reply(board, READ), qos=1)
            payload = json.dumps({"registers": list(names), "id": ident})
            await client.publish(topics.command(board, READ), payload, qos=1)
            async with asyncio.timeout(timeout_s):
                async for message in client.messages:
                    try:
                        body = loads_object(bytes(message.payload))  # type: ignore[arg-type]
                    except PayloadError:
                        continue
                    if body.get("id") != ident:
                        continue
                    if not body.get("ok"):
                        error = body.get("error") or {}
                        raise MqttObserveError(
                            f"the bridge of bench {bench_id!r} refused the read: "
                            f"{error.get('code')}: {error.get('message')}",
                            exit_code=2 if error.get("code") in ("UNKNOWN_REGISTER", "WRITE_ONLY") else 1,
                        )
                    return body
    except TimeoutError:
        raise MqttObserveError(
            f"no answer from a bridge of bench {bench_id!r} on {settings.redacted_url()} within "
            f"{timeout_s:g} s: is 'pneumo-bench bridge --bench-id {bench_id}' running there?"
        ) from None
    except aiomqtt.MqttError as exc:
        raise MqttObserveError(f"MQTT broker {settings.redacted_url()}: {exc}") from None
    raise MqttObserveError("the broker closed the connection before the bridge answered")


@contextlib.asynccontextmanager
async def telemetry_batches(
    settings: MqttSettings, bench_id: str, board: int
) -> AsyncIterator[AsyncIterator[TelemetryBatch]]:
    """``async with telemetry_batches(...) as batches: async for batch in batches``: the board's telemetry
    batches as the bench publishes them (undecodable messages skipped). :class:`MqttObserveError` when the
    broker cannot be reached."""

    topic = Topics(bench_id).telemetry(board)

    async def batches(client: Any) -> AsyncIterator[TelemetryBatch]:
        async for message in client.messages:
            try:
                yield decode_telemetry(bytes(message.payload))
            except (PayloadError, ValueError):
                continue

    try:
        async with _client(settings) as client:
            await client.subscribe(topic, qos=0)
            yield batches(client)
    except aiomqtt.MqttError as exc:
        raise MqttObserveError(f"MQTT broker {settings.redacted_url()}: {exc}") from None
