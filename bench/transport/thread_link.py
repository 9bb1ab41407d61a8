"""Links whose port has no file descriptor (``loop://``, ``rfc2217://``, ``spy://`` ...).

asyncio adapters that use ``add_reader`` cannot drive these (serial-and-pty.md, item 9), so one reader
thread blocks in ``read`` with a short timeout and one writer thread drains a queue; both hand results to
the event loop with ``call_soon_threadsafe``. Nothing here blocks the event loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import queue
import threading

import serial

from bench.errors import LinkClosed
from bench.transport.error_mapping import lost_error
from bench.transport.link import Link, LinkListener

THREAD_LINK_POLL_S: float = 0.005
"""Read timeout of the thread adapter's blocking read (loop://, rfc2217://): how fast it notices close."""

THREAD_LINK_READ_CHUNK: int = 4096
"""Largest read the thread adapter asks for at once."""

_STOP = object()
"""Sentinel that tells the writer thread to finish."""


class ThreadLink(Link):
    """A link served by a reader thread and a writer thread."""

    kind = "thread"

    def __init__(self, url: str, baudrate: int, listener: LinkListener, port: serial.SerialBase) -> None:
        super().__init__(url, baudrate, listener)
        self._port = port
        self._port.timeout = THREAD_LINK_POLL_S
        self._loop = asyncio.get_running_loop()
        self._stop = threading.Event()
        self._outgoing: queue.SimpleQueue[bytes | object] = queue.SimpleQueue()
        self._reader = threading.Thread(target=self._read_loop, name=f"link-read {url}", daemon=True)
        self._writer = threading.Thread(target=self._write_loop, name=f"link-write {url}", daemon=True)
        self._reader.start()
        self._writer.start()

    def write(self, data: bytes) -> None:
        if self._lost_exc is not None:
            raise self._lost_exc
        if not self.is_open:
            raise LinkClosed(f"link to {self.url} is closed")
        if data:
            self._outgoing.put(bytes(data))

    async def close(self) -> None:
        if self._closing or self._lost:
            return
        self._closing = True
        await self._loop.run_in_executor(None, self._shutdown)
        self._notify_lost(None)

    def _shutdown(self) -> None:
        """Stop both threads (the writer finishes what is queued), then close the port."""
        self._outgoing.put(_STOP)
        self._writer.join()
        self._stop.set()
        self._reader.join()
        self._port.close()

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                waiting = self._port.in_waiting
                data = self._port.read(min(max(waiting, 1), THREAD_LINK_READ_CHUNK))
            except (serial.SerialException, OSError) as exc:
                self._report_lost(exc)
                return
            if data:
                self._loop.call_soon_threadsafe(self._deliver, data)

    def _write_loop(self) -> None:
        while True:
            data = self._outgoing.get()
            if data is _STOP or self._lost or not isinstance(data, bytes):
                return
            try:
                self._port.write(data)
            except (serial.SerialException, OSError) as exc:
                self._report_lost(exc)
                return

    def _deliver(self, data: bytes) -> None:
        if not self._lost:
            self._listener.data_received(data)

    def _report_lost(self, exc: BaseException) -> None:
        if self._stop.is_set() or self._closing:
            return
        error = lost_error(self.url, exc)
        with contextlib.suppress(RuntimeError):  # the event loop is closed: nobody is listening any more
            self._loop.call_soon_threadsafe(self._notify_lost, error)
