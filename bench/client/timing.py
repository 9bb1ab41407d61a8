"""How long to wait for a reply: derived from the baud rate and the frame sizes, never guessed per call.

t_attempt(k) = ((request_bytes + reply_bytes) * 10 / baud + margin) * backoff^k

The first term is the time both frames spend on the wire at 8N1; the margin covers the board's turnaround,
the bridge's I2C transaction, USB-UART latency and host scheduling (:data:`bench.constants.REPLY_MARGIN_S`).
"""

from __future__ import annotations

from protocol.constants import MAX_WIRE_FRAME, UART_BITS_PER_BYTE

REPLY_MARGIN_S: float = 0.1
"""Allowance on top of the bytes' time on the wire for one request/reply: board turnaround, the bridge's
I2C transaction and bus timeout, USB-UART latency (an FTDI adapter adds up to 16 ms per direction) and a
loaded host scheduler."""

RETRY_ATTEMPTS: int = 4
"""Attempts per request (the first one included) before :class:`bench.errors.NoAnswer`."""

RETRY_BACKOFF: float = 2.0
"""Each retry waits this many times longer than the previous attempt."""

TICK_POLL_S: float = 0.002
"""First pause between reads of the device tick while waiting for it (telemetry wakes the wait sooner)."""

TICK_POLL_MAX_S: float = 0.05
"""The pause doubles per read up to this, so a long wait costs the device few requests."""


def wire_time_s(n_bytes: int, baudrate: int) -> float:
    """Seconds ``n_bytes`` take on an 8N1 UART: n * 10 / baud."""
    if baudrate <= 0:
        raise ValueError(f"baudrate must be positive, got {baudrate}")
    return n_bytes * UART_BITS_PER_BYTE / baudrate


def reply_timeout_s(
    baudrate: int,
    request_bytes: int,
    reply_bytes: int = MAX_WIRE_FRAME,
    margin_s: float = REPLY_MARGIN_S,
) -> float:
    """Timeout of the first attempt: wire time of the request and of the longest reply, plus the margin."""
    return wire_time_s(request_bytes + reply_bytes, baudrate) + margin_s


def attempt_timeouts(
    first_timeout_s: float, attempts: int = RETRY_ATTEMPTS, backoff: float = RETRY_BACKOFF
) -> tuple[float, ...]:
    """The timeout of each attempt: ``first * backoff^k`` for k = 0 .. attempts-1."""
    if attempts < 1:
        raise ValueError(f"attempts must be at least 1, got {attempts}")
    if backoff < 1.0:
        raise ValueError(f"backoff must be >= 1, got {backoff}")
    return tuple(first_timeout_s * backoff**k for k in range(attempts))
