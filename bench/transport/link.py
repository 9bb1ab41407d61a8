"""What the client needs from a serial link: bytes out, bytes in through a listener, loss reported once.

A :class:`Link` is opened by :func:`bench.transport.open_link`. It calls its listener from the event
loop's thread only (adapters that read in a thread hop back with ``call_soon_threadsafe``).
"""

from __future__ import annotations

import abc
from typing import Protocol


class LinkListener(Protocol):
    """Receives what arrives on a link, always in the event loop's thread."""

    def data_received(self, data: bytes) -> None:
        """Bytes from the device, in any chunking (the codec reassembles frames)."""

    def link_lost(self, exc: Exception | None) -> None:
        """The link ended: ``None`` when this program closed it, else the error (usually
        :class:`bench.errors.DeviceDisconnected`). Called at most once."""


class Link(abc.ABC):
    """An open serial link to a board (any pyserial URL)."""

    #: How the link does its I/O: ``"asyncio-serial"``, ``"asyncio-socket"`` or ``"thread"``.
    kind: str

    def __init__(self, url: str, baudrate: int, listener: LinkListener) -> None:
        self.url = url
        self.baudrate = baudrate
        self._listener = listener
        self._lost_exc: Exception | None = None
        self._closing = False
        self._lost = False

    @property
    def is_open(self) -> bool:
        """True until the link is closed or lost."""
        return not (self._closing or self._lost)

    @abc.abstractmethod
    def write(self, data: bytes) -> None:
        """Queue ``data`` for the device without blocking the event loop.

        Raises :class:`bench.errors.LinkClosed` after :meth:`close`, or the loss error after the
        device went away.
        """

    @abc.abstractmethod
    async def close(self) -> None:
        """Close the link and release the port; idempotent. The listener hears ``link_lost(None)``."""

    def _notify_lost(self, exc: Exception | None) -> None:
        """Report the end of the link to the listener, once."""
        if self._lost:
            return
        self._lost = True
        if exc is not None and not self._closing:
            self._lost_exc = exc
        self._listener.link_lost(None if self._closing else exc)
