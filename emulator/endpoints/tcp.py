"""The TCP endpoint: a listener (127.0.0.1 by default) whose every client is a link of its own.

Its listen URL is ``tcp://HOST:PORT``; pyserial reaches it as ``socket://127.0.0.1:PORT``. Port 0 asks
the kernel for a free port (read :attr:`TcpEndpoint.port` after :meth:`TcpEndpoint.open`). Any number of
clients (up to :data:`TCP_MAX_CLIENTS`) may be connected at once and come and go; which of them the bridge
serves is the arbiter's decision (:mod:`emulator.endpoints.arbiter`): the one that commands holds the
bridge, the others observe (their reads answered, their commands refused OTHER_HOST). An endpoint opened
with ``observers_only`` (the emulator's observer endpoint) has clients that only ever observe.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import urllib.parse
from collections.abc import Callable

from emulator.endpoints.errors import EndpointError
from emulator.endpoints.link import READ_CHUNK_BYTES, Link, LinkBytes, LinkOptions
from emulator.endpoints.registry import host_and_port, register

TCP_DEFAULT_HOST: str = "127.0.0.1"
"""TCP endpoints bind to the loopback interface unless told otherwise."""

TCP_LISTEN_BACKLOG: int = 8
"""Pending connections the TCP listener queues."""

TCP_MAX_CLIENTS: int = 32
"""Clients connected at once; one more is accepted and closed at once (and logged)."""

log = logging.getLogger(__name__)

LinkGone = Callable[[Link], None]


class TcpClientLink(Link):
    """The link to one connected TCP client."""

    def __init__(
        self,
        sock: socket.socket,
        endpoint: TcpEndpoint,
        peer: str,
        on_bytes: LinkBytes,
        options: LinkOptions,
    ) -> None:
        prefix = "observer" if endpoint.observers_only else endpoint.scheme
        super().__init__(f"{prefix} client {peer}", lambda data: on_bytes(self, data), options)
        self.observer_only = endpoint.observers_only
        self._sock = sock
        self._endpoint = endpoint
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._attach(sock.fileno())

    def close(self) -> None:
        """Take the socket off the loop and close it."""
        self._detach()
        self._sock.close()

    def _read_some(self) -> bytes:
        return self._sock.recv(READ_CHUNK_BYTES)

    def _write_some(self, data: bytearray) -> int:
        return self._sock.send(data)

    def _peer_gone(self, reason: str) -> None:
        self.close()
        self._endpoint.client_gone(self, reason)


@register("tcp")
class TcpEndpoint:
    """A TCP listener and its connected clients (each a :attr:`client_link`).

    ``on_bytes(link, data)`` gets every client's bytes; ``on_client_gone(link)`` is called when one leaves.
    A subclass that speaks a protocol of its own on the socket (:mod:`emulator.endpoints.rfc2217`) gives
    its client link class as ``client_link``, its scheme as ``scheme`` and its host URL in :attr:`url`.
    """

    client_link: type[TcpClientLink] = TcpClientLink
    scheme = "tcp"

    def __init__(
        self,
        on_bytes: LinkBytes,
        options: LinkOptions,
        *,
        port: int,
        host: str = TCP_DEFAULT_HOST,
        observers_only: bool = False,
    ) -> None:
        self.name = "observer endpoint" if observers_only else self.scheme
        self.host = host
        self.port = port
        self.observers_only = observers_only
        self._on_bytes = on_bytes
        self._options = options
        self._listener: socket.socket | None = None
        self._clients: list[TcpClientLink] = []
        self._faults = (0, 0, 0)
        self.clients_served = 0
        self.on_client_gone: LinkGone | None = None
        self.on_baud_change: Callable[[Link, int], None] | None = None
        """Called with a client's link and the bit rate it set (only a scheme that carries it calls it)."""

    @classmethod
    def from_url(
        cls, url: urllib.parse.SplitResult, on_bytes: LinkBytes, options: LinkOptions
    ) -> TcpEndpoint:
        """``tcp://HOST:PORT`` (for a subclass, its own scheme with the same address)."""
        host, port = host_and_port(url, TCP_DEFAULT_HOST)
        return cls(on_bytes, options, port=port, host=host)

    @classmethod
    def check_url(cls, url: urllib.parse.SplitResult) -> None:
        """A port must be given (0 = any free port)."""
        host_and_port(url, TCP_DEFAULT_HOST)

    def open(self) -> None:
        """Bind and listen; raises :class:`EndpointError` naming the address if that fails."""
        try:
            listener = socket.create_server((self.host, self.port), backlog=TCP_LISTEN_BACKLOG)
        except OSError as error:
            raise EndpointError(
                f"{self.scheme}: cannot listen on {self.host}:{self.port}: {error.strerror or error}"
            ) from error
        listener.setblocking(False)
        self.port = listener.getsockname()[1]
        self._listener = listener
        asyncio.get_running_loop().add_reader(listener.fileno(), self._accept)

    @property
    def url(self) -> str:
        """The pyserial URL of this endpoint."""
        return f"socket://{self.address}"

    @property
    def device(self) -> str:
        """What ``--json`` announces under the scheme's name: the URL."""
        return self.url

    link = None  # a network endpoint publishes no symlink

    @property
    def address(self) -> str:
        """``host:port`` as a URL writes it (an IPv6 host in brackets)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{host}:{self.port}"

    @property
    def clients(self) -> tuple[TcpClientLink, ...]:
        """The connected clients' links, in the order they connected."""
        return tuple(self._clients)

    @property
    def pending_bytes(self) -> int:
        """Bytes queued for the connected clients and not yet taken by the kernel (0 with none)."""
        return sum(client.outbox.pending_bytes for client in self._clients)

    def close(self) -> None:
        """Close every client and the listener."""
        for client in self._clients:
            client.close()
        self._clients.clear()
        if self._listener is not None:
            asyncio.get_running_loop().remove_reader(self._listener.fileno())
            self._listener.close()
            self._listener = None

    def poll_input(self) -> bool:
        """Read every client's pending bytes without waiting; True if any were read."""
        read = False
        for client in list(self._clients):
            read = client.poll_input() or read
        return read

    def set_faults(self, drop_ppm: int, ber_ppm: int, latency_us: int) -> None:
        """Link-fault settings for the current and future clients."""
        self._faults = (drop_ppm, ber_ppm, latency_us)
        for client in self._clients:
            client.set_faults(drop_ppm, ber_ppm, latency_us)

    def client_gone(self, client: TcpClientLink, reason: str) -> None:
        """Called by a client link when its peer left."""
        if client in self._clients:
            self._clients.remove(client)
            log.info("%s: %s left (%s)", self.name, client.name, reason)
            if self.on_client_gone is not None:
                self.on_client_gone(client)

    def _accept(self) -> None:
        assert self._listener is not None
        try:
            sock, peer = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError as error:
            log.warning("%s: accept failed: %s", self.name, error)
            return
        where = f"{peer[0]}:{peer[1]}"
        if len(self._clients) >= TCP_MAX_CLIENTS:
            log.warning("%s: turning %s away: %d clients are connected", self.name, where, TCP_MAX_CLIENTS)
            sock.close()
            return
        client = self.client_link(sock, self, where, self._on_bytes, self._options)
        client.set_faults(*self._faults)
        self._clients.append(client)
        self.clients_served += 1
        log.info("%s: %s connected to %s", self.name, client.name, self.url)
