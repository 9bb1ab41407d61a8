"""The broker connection: open it with the last will, keep it open, and reopen it with backoff.

:func:`run_connection` connects (aiomqtt), runs a session coroutine on the open client until the session
returns (the owner is closing) or the connection fails, then waits a backoff delay and connects again -
until the ``stop`` event is set. The session is where the owner restores its subscriptions and state after
every (re)connect. A broker that is down, slow or restarting only costs reconnect attempts (counted); a
broker that answers and refuses the client (bad user name or password, not authorised, a client id or
protocol it rejects) is refused :data:`REFUSED_ATTEMPTS` times in a row and then raised as
:class:`BrokerRefused`: retrying wrong credentials for ever would hide the mistake.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

import aiomqtt
from aiomqtt.exceptions import MqttConnectError

from bench.errors import UsageError
from bench.mqtt.backoff import Backoff
from bench.mqtt.settings import PASSWORD_ENV, MqttSettings
from bench.mqtt.topics import AVAILABILITY_OFFLINE, QOS_CONTROL

KEEPALIVE_S: int = 10
"""MQTT keepalive: the broker publishes the last will about 1.5 keepalives after the bench dies silently."""

BROKER_TIMEOUT_S: float = 3.0
"""Longest wait for one broker operation (connect, a QoS 1 publish, a subscribe) before the connection is
treated as lost and re-opened: a stalled broker costs at most this, and never the producer."""

REFUSED_ATTEMPTS: int = 3
"""Connections in a row a broker may refuse before :class:`BrokerRefused` is raised."""

REFUSAL_CODES: frozenset[int] = frozenset({1, 2, 4, 5, 0x84, 0x85, 0x86, 0x87, 0x8C})
"""CONNACK codes that are a refusal of this client, not an outage: MQTT 3.1.1's 1 (protocol version),
2 (client identifier), 4 (user name or password), 5 (not authorised) and MQTT 5's reason codes for the same
(0x84-0x87) and a bad authentication method (0x8C). 3 (server unavailable) is an outage."""

log = logging.getLogger(__name__)


class BrokerRefused(UsageError):
    """The broker answered and refused this client (credentials, authorisation, client id)."""


def _refusal_code(exc: BaseException) -> int | None:
    if not isinstance(exc, MqttConnectError):
        return None
    rc = exc.rc
    code = rc if isinstance(rc, int) else getattr(rc, "value", None)
    return code if isinstance(code, int) and code in REFUSAL_CODES else None


Session = Callable[[aiomqtt.Client], Awaitable[None]]

NO_DELAY = ((socket.IPPROTO_TCP, socket.TCP_NODELAY, 1),)
"""Nagle's algorithm off: a telemetry batch is one small write that should leave at once, not wait for the
ACK of the previous one (paho leaves Nagle on)."""


@dataclass(slots=True)
class ConnectionStats:
    """What the connection loop has been through. ``connects`` counts successful connections (the first
    one included), ``failures`` failed attempts and lost connections."""

    connected: bool = False
    connects: int = 0
    failures: int = 0
    last_error: str | None = None

    @property
    def reconnects(self) -> int:
        return max(0, self.connects - 1)


def last_will(availability_topic: str) -> aiomqtt.Will:
    """The will the broker publishes if the bench dies: ``offline``, retained, at least once."""
    return aiomqtt.Will(availability_topic, AVAILABILITY_OFFLINE, qos=QOS_CONTROL, retain=True)


def make_client(
    settings: MqttSettings,
    will: aiomqtt.Will,
    *,
    keepalive_s: int = KEEPALIVE_S,
    timeout_s: float = BROKER_TIMEOUT_S,
) -> aiomqtt.Client:
    """An aiomqtt client for ``settings`` with the last will (must be called inside a running loop)."""
    return aiomqtt.Client(
        **settings.client_kwargs(),
        will=will,
        keepalive=keepalive_s,
        timeout=timeout_s,
        socket_options=NO_DELAY,
    )


async def run_connection(
    settings: MqttSettings,
    will: aiomqtt.Will,
    session: Session,
    stop: asyncio.Event,
    *,
    stats: ConnectionStats | None = None,
    backoff: Backoff | None = None,
    keepalive_s: int = KEEPALIVE_S,
    timeout_s: float = BROKER_TIMEOUT_S,
) -> ConnectionStats:
    """Keep a connection to the broker until ``stop`` is set (see the module docstring).

    The session runs with the connected client; when it returns normally the loop ends (a clean
    disconnect: the broker does NOT publish the will). When it raises ``aiomqtt.MqttError`` or ``OSError``
    the connection is counted as lost and reopened after ``backoff.next_delay()``.
    """
    stats = stats if stats is not None else ConnectionStats()
    backoff = backoff if backoff is not None else Backoff()
    url = settings.redacted_url()
    refused = 0
    while not stop.is_set():
        try:
            client = make_client(settings, will, keepalive_s=keepalive_s, timeout_s=timeout_s)
            async with client:
                stats.connected = True
                stats.connects += 1
                backoff.reset()
                log.info("MQTT connected to %s (connection %d)", url, stats.connects)
                await session(client)
                stats.connected = False
                return stats
        except (aiomqtt.MqttError, OSError) as exc:
            stats.connected = False
            stats.failures += 1
            stats.last_error = f"{type(exc).__name__}: {exc}"
            if _refusal_code(exc) is not None:
                refused += 1
                if refused >= REFUSED_ATTEMPTS:
                    raise BrokerRefused(
                        f"MQTT broker {url} refused the connection {refused} times: {exc}; check the user "
                        f"name and password (the URL, or {PASSWORD_ENV}) and the broker's access rules"
                    ) from exc
            else:
                refused = 0
            first = backoff.attempt == 0  # warn once per outage, not at every retry
            delay = backoff.next_delay()
            log.log(
                logging.WARNING if first else logging.DEBUG,
                "MQTT broker %s unavailable (%s); retrying in %.2f s",
                url,
                stats.last_error,
                delay,
            )
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=delay)
    stats.connected = False
    return stats
