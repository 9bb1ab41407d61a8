"""The TCP endpoint: a listener (127.0.0.1 by default) serving one client at a time, like a serial port.

Its listen URL is ``tcp://HOST:PORT``; pyserial reaches it as ``socket://127.0.0.1:PORT``. Port 0 asks
the kernel for a free port (read :attr:`TcpEndpoint.port` after :meth:`TcpEndpoint.open`). A client may
leave and come back, or another client may connect after it; while one is connected, a second connection
is refused: accepted, its requests are answered OTHER_HOST (:mod:`emulator.endpoints.refusal`) until it
leaves, and it is logged and counted in ``refused``, so two hosts never drive the same boards and the
second one is told why. When no client is connected, outgoing frames go nowhere (as bytes on an unplugged
serial line) and are not counted as drops.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import urllib.parse
from collections.abc import Callable, Sequence

from emulator.endpoints.errors import EndpointError
from emulator.endpoints.link import READ_CHUNK_BYTES, BytesSink, Link, LinkOptions
from emulator.endpoints.refusal import OtherHostRefusal
from emulator.endpoints.registry import host_and_port, register

TCP_DEFAULT_HOST: str = "127.0.0.1"
"""TCP endpoints bind to the loopback interface unless told otherwise."""

TCP_LISTEN_BACKLOG: int = 4
"""Pending connections the TCP listener queues (one client is served at a time)."""

log = logging.getLogger(__name__)


class TcpClientLink(Link):
    """The link to one connected TCP client."""

    def __init__(
        self, sock: socket.socket, endpoint: TcpEndpoint, on_bytes: BytesSink, options: LinkOptions
    ) -> None:
        super().__init__(endpoint.name, on_bytes, options)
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
    """A TCP listener; :meth:`send`, :meth:`poll_input` and :meth:`set_faults` act on the current client.

    A subclass that speaks a protocol of its own on the socket (:mod:`emulator.endpoints.rfc2217`) gives
    its client link class as ``client_link``, its scheme as ``name`` and its host URL in :attr:`url`.
    """

    client_link: type[TcpClientLink] = TcpClientLink
    name = "tcp"

    def __init__(
        self, on_bytes: BytesSink, options: LinkOptions, *, port: int, host: str = TCP_DEFAULT_HOST
    ) -> None:
        self.host = host
        self.port = port
        self._on_bytes = on_bytes
        self._options = options
        self._listener: socket.socket | None = None
        self._client: TcpClientLink | None = None
        self._refused: set[TcpClientLink] = set()
        self._faults = (0, 0, 0)
        self.clients_served = 0
        self.refused = 0
        self.on_client_gone: Callable[[], None] | None = None
        """Called when the served client disconnects (its host no longer holds the bridge)."""
        self.on_baud_change: Callable[[int], None] | None = None
        """Called with the bit rate the served client sets (only a scheme that carries it calls it)."""

    @classmethod
    def from_url(
        cls, url: urllib.parse.SplitResult, on_bytes: BytesSink, options: LinkOptions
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
                f"{self.name}: cannot listen on {self.host}:{self.port}: {error.strerror or error}"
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
    def pending_bytes(self) -> int:
        """Bytes queued for the connected client and not yet taken by the kernel (0 with none)."""
        return 0 if self._client is None else self._client.outbox.pending_bytes

    @property
    def client(self) -> TcpClientLink | None:
        """The connected client's link, if any."""
        return self._client

    def close(self) -> None:
        """Close the client and the listener."""
        if self._client is not None:
            self._client.close()
            self._client = None
        for link in self._refused:
            link.close()
        self._refused.clear()
        if self._listener is not None:
            asyncio.get_running_loop().remove_reader(self._listener.fileno())
            self._listener.close()
            self._listener = None

    def send(self, frames: Sequence[bytes], telemetry: Sequence[bool]) -> int:
        """Send to the connected client (nowhere if none); returns telemetry frames dropped."""
        client = self._client
        return 0 if client is None else client.send(frames, telemetry)

    def poll_input(self) -> bool:
        """Read the client's pending bytes without waiting; True if any were read."""
        client = self._client
        return False if client is None else client.poll_input()

    def set_faults(self, drop_ppm: int, ber_ppm: int, latency_us: int) -> None:
        """Link-fault settings for the current and future clients."""
        self._faults = (drop_ppm, ber_ppm, latency_us)
        if self._client is not None:
            self._client.set_faults(drop_ppm, ber_ppm, latency_us)

    def client_gone(self, client: TcpClientLink, reason: str) -> None:
        """Called by the client link when its peer left."""
        if client is self._client:
            log.info("%s: client left (%s); waiting for the next one on %s", self.name, reason, self.url)
            self._client = None
            if self.on_client_gone is not None:
                self.on_client_gone()
        self._refused.discard(client)

    def _accept(self) -> None:
        assert self._listener is not None
        try:
            sock, peer = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError as error:
            log.warning("%s: accept failed: %s", self.name, error)
            return
        if self._client is not None:
            self.refused += 1
            log.warning("%s: refusing %s:%s, a client is already connected", self.name, peer[0], peer[1])
            refusal = OtherHostRefusal()
            holder: list[TcpClientLink] = []

            def answer(data: bytes) -> None:
                replies = refusal.replies(data)
                if replies and holder:
                    holder[0].send(replies, [False] * len(replies))

            link = self.client_link(sock, self, answer, self._options)
            holder.append(link)
            self._refused.add(link)
            return
        self._client = self.client_link(sock, self, self._on_bytes, self._options)
        self._client.set_faults(*self._faults)
        self.clients_served += 1
        log.info("%s: client %s:%s connected", self.name, peer[0], peer[1])
