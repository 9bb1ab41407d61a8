"""One byte link of the emulator on the asyncio loop: a non-blocking fd, bounded output, pacing, faults.

A :class:`Link` moves bytes between the host and the bridge over one non-blocking file descriptor (a pty
master, a TCP client socket; subclasses say how to read and write it). It never blocks: reads come from
``loop.add_reader``, writes go straight to the fd and, when the kernel buffer is full, wait in the
bounded :class:`~emulator.endpoints.outbox.Outbox` for ``loop.add_writer``. Both directions pass through
a seeded :class:`~emulator.endpoints.linkfaults.LinkFaultInjector` and a
:class:`~emulator.endpoints.pacing.LinePacer` (byte pacing at the baud rate and added latency, both off
by default), in the order a real link applies them: bit errors and lost bytes on the wire, then the
adapter's delivery time.
"""

from __future__ import annotations

import asyncio
import logging
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from emulator.endpoints.linkfaults import LinkFaultInjector
from emulator.endpoints.outbox import Outbox
from emulator.endpoints.pacing import LinePacer

READ_CHUNK_BYTES: int = 4096
"""Largest read from a link in one call."""

OUTBOX_TELEMETRY_LIMIT_BYTES: int = 4096
"""A link's backlog (bytes queued by the emulator, not yet taken by the kernel) beyond which a new
telemetry frame is dropped and counted instead of queued: the control loop never waits for a reader."""

OUTBOX_REPLY_LIMIT_BYTES: int = 65536
"""Backlog beyond which even a reply is dropped (and counted, and logged): only a host that sends
requests and never reads the answers gets there."""

log = logging.getLogger(__name__)

BytesSink = Callable[[bytes], None]

LinkBytes = Callable[["Link", bytes], None]
"""What an endpoint hands the emulator: the bytes and the link (the pty, one TCP client) they came on, so
that the arbiter (:mod:`emulator.endpoints.arbiter`) decides per link."""


@dataclass(frozen=True, slots=True)
class LinkOptions:
    """How a link behaves: fault seed, byte pacing (``baud`` None = unpaced), added latency, limits."""

    seed: int = 0
    baud: int | None = None
    latency_s: float = 0.0
    telemetry_limit_bytes: int = OUTBOX_TELEMETRY_LIMIT_BYTES
    reply_limit_bytes: int = OUTBOX_REPLY_LIMIT_BYTES


class Link:
    """A bidirectional byte link between the host and the bridge (abstract: see the subclasses).

    ``on_bytes`` receives the host's bytes (after faults and delay), in order, any chunking.
    Counters: ``bytes_in``, ``bytes_out``, the outbox's ``telemetry_dropped`` and ``replies_dropped``.
    """

    observer_only: bool = False
    """True for a link that may only observe (a client of the emulator's observer endpoint)."""

    def __init__(self, name: str, on_bytes: BytesSink, options: LinkOptions) -> None:
        self.name = name
        self._on_bytes = on_bytes
        self._loop = asyncio.get_running_loop()
        self._fd: int | None = None
        self.outbox = Outbox(options.telemetry_limit_bytes, options.reply_limit_bytes)
        self._out_pacer = LinePacer(options.baud, options.latency_s)
        self._in_pacer = LinePacer(options.baud, options.latency_s)
        self._out_faults = LinkFaultInjector(_derive_seed(options.seed, name, "out"))
        self._in_faults = LinkFaultInjector(_derive_seed(options.seed, name, "in"))
        self._fault_latency_s = 0.0
        self._inbox: deque[tuple[float, bytes]] = deque()
        self._release_timer: asyncio.TimerHandle | None = None
        self._inbox_timer: asyncio.TimerHandle | None = None
        self._writer_armed = False
        self._reply_drop_logged = False
        self.bytes_in = 0
        self.bytes_out = 0

    # ------------------------------------------------------------------ subclass hooks
    def _read_some(self) -> bytes:
        """Read what is available (raises BlockingIOError when nothing is; b"" when the peer left)."""
        raise NotImplementedError

    def _write_some(self, data: bytearray) -> int:
        """Write a prefix of ``data``, return its length (raises BlockingIOError when the kernel is full)."""
        raise NotImplementedError

    def _peer_gone(self, reason: str) -> None:
        """The other side went away (EOF or an error): the subclass decides what that means."""
        raise NotImplementedError

    def _to_wire(self, frame: bytes) -> bytes:
        """A frame as the link's carrier sends it, after the line's faults (a subclass escapes its bytes)."""
        return frame

    def _send_raw(self, data: bytes) -> None:
        """Queue the carrier's own bytes (no faults, no escaping), in order behind the frames queued."""
        if self._fd is not None and data:
            self.outbox.offer(data, False, None)
            self._release_and_flush()

    # ------------------------------------------------------------------ lifecycle
    @property
    def is_open(self) -> bool:
        """True while the link has a file descriptor on the loop."""
        return self._fd is not None

    def _attach(self, fd: int) -> None:
        self._fd = fd
        self._loop.add_reader(fd, self._on_readable)

    def _detach(self) -> None:
        """Take the fd off the loop and forget what was queued (the fd itself belongs to the subclass)."""
        if self._fd is not None:
            self._loop.remove_reader(self._fd)
            if self._writer_armed:
                self._loop.remove_writer(self._fd)
        self._writer_armed = False
        self._fd = None
        for timer in (self._release_timer, self._inbox_timer):
            if timer is not None:
                timer.cancel()
        self._release_timer = None
        self._inbox_timer = None
        self._inbox.clear()
        self.outbox.clear()
        self._out_pacer.reset()
        self._in_pacer.reset()

    # ------------------------------------------------------------------ faults
    def set_faults(self, drop_ppm: int, ber_ppm: int, latency_us: int) -> None:
        """Apply the fixture's link-fault registers to both directions (cheap when unchanged)."""
        self._out_faults.configure(drop_ppm, ber_ppm)
        self._in_faults.configure(drop_ppm, ber_ppm)
        self._fault_latency_s = latency_us / 1e6

    @property
    def fault_counts(self) -> tuple[int, int]:
        """(bytes dropped, bits flipped) by fault injection, both directions."""
        out_f, in_f = self._out_faults, self._in_faults
        return out_f.bytes_dropped + in_f.bytes_dropped, out_f.bits_flipped + in_f.bits_flipped

    # ------------------------------------------------------------------ output
    def send(self, frames: Sequence[bytes], telemetry: Sequence[bool]) -> int:
        """Queue ``frames`` (``telemetry[i]`` says whether frame i is telemetry) and write what can go.

        Returns the number of telemetry frames dropped because the backlog was full. Never blocks.
        """
        if self._fd is None:
            return 0
        outbox = self.outbox
        pacer = self._out_pacer
        faults = self._out_faults
        extra = self._fault_latency_s
        immediate = pacer.is_immediate(extra)
        now = self._loop.time()
        dropped_before = outbox.telemetry_dropped
        replies_before = outbox.replies_dropped
        for frame, is_telemetry in zip(frames, telemetry, strict=True):
            if not outbox.admits(len(frame), is_telemetry):
                outbox.offer(frame, is_telemetry, None)  # refused: counted by the outbox
                continue
            if faults.active:
                frame = faults.apply(frame)
            frame = self._to_wire(frame)
            due = None if immediate else pacer.delivery_time(now, len(frame), extra)
            outbox.offer(frame, is_telemetry, due)
        if outbox.replies_dropped != replies_before:
            self._log_reply_drop()
        if immediate:
            self._flush()
        else:
            self._release_and_flush()
        return outbox.telemetry_dropped - dropped_before

    def _log_reply_drop(self) -> None:
        if not self._reply_drop_logged:
            log.warning(
                "%s: the host is not reading: dropping replies (%d so far)",
                self.name,
                self.outbox.replies_dropped,
            )
            self._reply_drop_logged = True

    def _release_and_flush(self) -> None:
        outbox = self.outbox
        outbox.release_due(self._loop.time())
        self._flush()
        due = outbox.next_due_s
        if due is None or self._fd is None:
            return
        timer = self._release_timer
        if timer is not None:
            if timer.when() <= due:
                return  # the pending timer comes first (delivery instants never go backwards)
            timer.cancel()
        self._release_timer = self._loop.call_at(due, self._on_release_timer)

    def _on_release_timer(self) -> None:
        self._release_timer = None
        self._release_and_flush()

    def _flush(self) -> None:
        outbox = self.outbox
        data = outbox.writable
        while data and self._fd is not None:
            try:
                written = self._write_some(data)
            except BlockingIOError:
                written = 0
            except OSError as error:
                self._peer_gone(f"write failed: {error}")
                return
            self.bytes_out += written
            outbox.consume(written)
            if data:
                self._arm_writer()
                return
        self._reply_drop_logged = False
        self._disarm_writer()

    def _arm_writer(self) -> None:
        if not self._writer_armed and self._fd is not None:
            self._loop.add_writer(self._fd, self._flush)
            self._writer_armed = True

    def _disarm_writer(self) -> None:
        if self._writer_armed and self._fd is not None:
            self._loop.remove_writer(self._fd)
        self._writer_armed = False

    # ------------------------------------------------------------------ input
    def poll_input(self) -> bool:
        """Read what the host has sent, if anything, without waiting; True if bytes were read."""
        if self._fd is None:
            return False
        try:
            data = self._read_some()
        except BlockingIOError:
            return False
        except OSError as error:
            self._peer_gone(f"read failed: {error}")
            return False
        if not data:
            self._peer_gone("end of stream")
            return False
        self._receive(data)
        return True

    def _on_readable(self) -> None:
        self.poll_input()

    def _receive(self, data: bytes) -> None:
        self.bytes_in += len(data)
        if self._in_faults.active:
            data = self._in_faults.apply(data)
            if not data:
                return
        extra = self._fault_latency_s
        if self._in_pacer.is_immediate(extra) and not self._inbox:
            self._on_bytes(data)
            return
        due = self._in_pacer.delivery_time(self._loop.time(), len(data), extra)
        self._inbox.append((due, data))
        if self._inbox_timer is None:
            self._inbox_timer = self._loop.call_at(self._inbox[0][0], self._deliver_inbox)

    def _deliver_inbox(self) -> None:
        self._inbox_timer = None
        now = self._loop.time()
        inbox = self._inbox
        while inbox and inbox[0][0] <= now:
            self._on_bytes(inbox.popleft()[1])
        if inbox and self._fd is not None:
            self._inbox_timer = self._loop.call_at(inbox[0][0], self._deliver_inbox)


def _derive_seed(seed: int, name: str, direction: str) -> str:
    """A distinct, reproducible fault seed per link and direction (``random.Random`` hashes a string seed
    with SHA-512, independent of PYTHONHASHSEED)."""
    return f"{seed}/{name}/{direction}"
