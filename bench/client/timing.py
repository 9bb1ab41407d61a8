"""How long to wait for a reply: derived from the frame sizes on the wire and the link's measured latency.

t_attempt(k) = min(((request_bytes + reply_bytes) * 10 / baud + margin) * backoff^k, MAX_ATTEMPT_TIMEOUT_S)

The first term is the time both frames spend on the wire at 8N1; the margin covers the board's turnaround,
the bridge's I2C transaction, USB-UART latency and host scheduling. Until the link has answered, the margin
is :data:`REPLY_MARGIN_S`; then it follows the measured reply latency beyond the wire time
(:class:`RttEstimator`: smoothed latency plus four times its mean deviation, as RFC 6298's timeout), within
[:data:`MIN_REPLY_MARGIN_S`, :data:`MAX_REPLY_MARGIN_S`]. So a fast link (the emulator in lockstep) loses
little time to a dropped frame, a slow one (USB-UART, a loaded host) is not retried spuriously, and the
backoff is bounded so that a burst of losses costs seconds, not minutes.
"""

from __future__ import annotations

from protocol.constants import MAX_WIRE_FRAME, UART_BITS_PER_BYTE

REPLY_MARGIN_S: float = 0.1
"""Allowance on top of the bytes' time on the wire for one request/reply: board turnaround, the bridge's
I2C transaction and bus timeout, USB-UART latency (an FTDI adapter adds up to 16 ms per direction) and a
loaded host scheduler."""

MIN_REPLY_MARGIN_S: float = 0.02
"""Smallest margin the measured latency may bring the timeout down to: a loaded host's scheduler stalls for
tens of milliseconds, and a spurious retry costs a frame each way."""

MAX_REPLY_MARGIN_S: float = 1.0
"""Largest margin the measured latency may raise the timeout to."""

MAX_ATTEMPT_TIMEOUT_S: float = 0.5
"""The backoff stops growing an attempt's timeout here: the retries of a lossy link keep coming."""

RETRY_ATTEMPTS: int = 8
"""Attempts per request (the first one included) before :class:`bench.errors.NoAnswer`: at 1 % byte drop a
60-byte round trip fails about one time in three, and eight attempts fail together about once in 3000."""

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
    first_timeout_s: float,
    attempts: int = RETRY_ATTEMPTS,
    backoff: float = RETRY_BACKOFF,
    max_timeout_s: float = MAX_ATTEMPT_TIMEOUT_S,
) -> tuple[float, ...]:
    """The timeout of each attempt: ``min(first * backoff^k, max(max_timeout_s, first))`` for
    k = 0 .. attempts-1 (the cap never shortens the first attempt below the frames' own time)."""
    if attempts < 1:
        raise ValueError(f"attempts must be at least 1, got {attempts}")
    if backoff < 1.0:
        raise ValueError(f"backoff must be >= 1, got {backoff}")
    cap = max(max_timeout_s, first_timeout_s)
    return tuple(min(first_timeout_s * backoff**k, cap) for k in range(attempts))


class RttEstimator:
    """The link's reply latency beyond the frames' wire time, smoothed (RFC 6298: SRTT and RTTVAR with
    gains 1/8 and 1/4), fed only by replies to first attempts (Karn: a reply to a retried request could
    belong to either attempt)."""

    __slots__ = ("rttvar_s", "samples", "srtt_s")

    def __init__(self) -> None:
        self.srtt_s = 0.0
        self.rttvar_s = 0.0
        self.samples = 0

    def observe(self, latency_s: float) -> None:
        """One measured latency (reply time minus the frames' wire time, s; clipped at 0)."""
        r = max(0.0, latency_s)
        if self.samples == 0:
            self.srtt_s, self.rttvar_s = r, r / 2
        else:
            self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - r)
            self.srtt_s = 0.875 * self.srtt_s + 0.125 * r
        self.samples += 1

    def margin_s(self, initial_s: float) -> float:
        """The timeout margin: ``initial_s`` until a latency was measured, then SRTT + 4 RTTVAR within
        [MIN_REPLY_MARGIN_S, MAX_REPLY_MARGIN_S]."""
        if self.samples == 0:
            return initial_s
        return min(max(self.srtt_s + 4.0 * self.rttvar_s, MIN_REPLY_MARGIN_S), MAX_REPLY_MARGIN_S)
