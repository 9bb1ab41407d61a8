"""Open any pyserial URL as a :class:`bench.transport.link.Link`, choosing the adapter it needs."""

from __future__ import annotations

import asyncio
import io
import urllib.parse
from typing import Any

import serial

from bench.errors import BadPortUrl
from bench.transport.asyncio_link import AsyncioLink
from bench.transport.error_mapping import open_error
from bench.transport.link import Link, LinkListener
from bench.transport.thread_link import ThreadLink
from protocol.constants import DEFAULT_BAUD

SOCKET_SCHEME = "socket"


def url_scheme(url: str) -> str:
    """The pyserial URL scheme (``"loop"``, ``"socket"`` ...), or ``""`` for a device path."""
    return urllib.parse.urlparse(url).scheme if "://" in url else ""


def has_file_descriptor(port: serial.SerialBase) -> bool:
    """True when the opened port exposes a file descriptor the event loop can watch."""
    try:
        port.fileno()
    except (io.UnsupportedOperation, AttributeError, OSError, ValueError):
        return False
    return True


def _open_port(url: str, baudrate: int) -> serial.SerialBase:
    """Blocking open (run in an executor). Device paths are locked (advisory flock) so two benches do
    not share one board by accident."""
    options: dict[str, Any] = {"baudrate": baudrate, "timeout": 0, "write_timeout": None}
    if not url_scheme(url):
        options["exclusive"] = True
    return serial.serial_for_url(url, **options)


async def open_link(url: str, listener: LinkListener, *, baudrate: int = DEFAULT_BAUD) -> Link:
    """Open ``url`` (``/dev/ttyUSB0``, ``/dev/pts/N``, ``socket://host:port``, ``loop://`` ...).

    Ports with a file descriptor get the event-loop adapter; the others the thread adapter. Raises
    :class:`bench.errors.PortNotFound`, :class:`~bench.errors.PortPermissionDenied`,
    :class:`~bench.errors.PortBusy` or :class:`~bench.errors.BadPortUrl` with the URL named.
    """
    if not isinstance(url, str) or not url.strip():
        raise BadPortUrl(str(url), "empty port name")
    if not isinstance(baudrate, int) or isinstance(baudrate, bool) or baudrate <= 0:
        raise BadPortUrl(url, f"baud rate must be a positive integer, got {baudrate!r}")
    loop = asyncio.get_running_loop()
    try:
        if url_scheme(url) == SOCKET_SCHEME:
            return await AsyncioLink.from_socket_url(url, baudrate, listener)
        port = await loop.run_in_executor(None, _open_port, url, baudrate)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise open_error(url, exc) from exc
    if has_file_descriptor(port):
        return await AsyncioLink.from_serial(url, baudrate, listener, port)
    return ThreadLink(url, baudrate, listener, port)
