"""When a frame comes out of an emulated UART link: byte pacing at the baud rate plus added latency.

A pty moves bytes in about 0.1 ms whatever its "baud rate"; a real USB-UART does not. With pacing on,
the line is modelled as a FIFO serialiser: 8N1 framing carries ``baud / 10`` bytes per second, so a frame
of n bytes occupies the line for n * 10 / baud seconds, starting when the line becomes free:

    start_k = max(t_enqueue_k, done_(k-1)),   done_k = start_k + n_k * 10 / baud

and the frame is handed to the reader at ``done_k + latency`` (an FTDI adapter adds up to 16 ms by
default: its latency timer). Delivery instants never go backwards, so frames stay in order even when the
added latency is lowered mid-stream.
"""

from __future__ import annotations

from protocol.constants import UART_BITS_PER_BYTE


class LinePacer:
    """Delivery instants (monotonic seconds) of the frames queued on one link direction.

    ``baud`` None means unpaced (bytes go at once); ``latency_s`` is the configured added latency. The
    ``extra_latency_s`` of :meth:`delivery_time` is the fixture's LINK_LATENCY_US fault, added on top.
    """

    __slots__ = ("_last_delivery", "_line_free_at", "_s_per_byte", "baud", "latency_s")

    def __init__(self, baud: int | None = None, latency_s: float = 0.0) -> None:
        if baud is not None and baud <= 0:
            raise ValueError(f"baud must be a positive integer, got {baud}")
        if latency_s < 0:
            raise ValueError(f"latency must be >= 0 s, got {latency_s}")
        self.baud = baud
        self.latency_s = latency_s
        self._s_per_byte = 0.0 if baud is None else UART_BITS_PER_BYTE / baud
        self._line_free_at = 0.0
        self._last_delivery = 0.0

    @property
    def paced(self) -> bool:
        """True when bytes are paced at a baud rate."""
        return self.baud is not None

    def is_immediate(self, extra_latency_s: float = 0.0) -> bool:
        """True when frames go out at once (no pacing, no latency of any kind)."""
        return self.baud is None and self.latency_s == 0.0 and extra_latency_s == 0.0

    def delivery_time(self, now_s: float, n_bytes: int, extra_latency_s: float = 0.0) -> float:
        """The instant a frame of ``n_bytes`` queued at ``now_s`` reaches the reader."""
        if self.baud is None:
            done = now_s
        else:
            start = now_s if now_s > self._line_free_at else self._line_free_at
            done = start + n_bytes * self._s_per_byte
            self._line_free_at = done
        delivery = done + self.latency_s + extra_latency_s
        if delivery < self._last_delivery:
            delivery = self._last_delivery
        self._last_delivery = delivery
        return delivery

    def reset(self) -> None:
        """Forget the line's backlog (a new client: nothing is on the wire any more)."""
        self._line_free_at = 0.0
        self._last_delivery = 0.0
