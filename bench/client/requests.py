"""Request/reply over a link: one request in flight, matched by (address, sequence), retried with the
same sequence and the same bytes.

Why one at a time: the board keeps, per source, only the LAST request's sequence and reply (the
protocol's ReplyCache). A retry is recognised as a retry only while it is still the last request the
board saw; with a second request in flight, a retry of the first would be applied again. So requests
are serialised by a lock; telemetry, which needs no request, flows meanwhile.

Timeouts follow the frames' wire time and the link's measured latency (:mod:`bench.client.timing`).

Sequence numbers start at a random value and advance by one per request (never per retry), so two
consecutive requests never share a sequence and a new session is unlikely to repeat the previous
session's last (cached) request. Replies that match nothing in flight (a late answer to an attempt
already retried) are counted and dropped.
"""

from __future__ import annotations

import asyncio
import secrets
from collections.abc import Callable
from dataclasses import dataclass

from bench.client.timing import (
    REPLY_MARGIN_S,
    RETRY_ATTEMPTS,
    RETRY_BACKOFF,
    RttEstimator,
    attempt_timeouts,
    reply_timeout_s,
    wire_time_s,
)
from bench.errors import LinkClosed, NoAnswer
from bench.transport import Link
from protocol.codec import encode
from protocol.constants import GENERAL_CALL_ADDRESS, SEQUENCE_MODULUS
from protocol.messages import Message, SyncWrite, WriteRequest


@dataclass
class RequestStats:
    """Counters of the request channel."""

    requests: int = 0
    retries: int = 0
    no_answer: int = 0
    stale_replies: int = 0
    writes: int = 0
    """WriteRequests and SyncWrites sent (each once, however many attempts it took)."""
    writes_answered: int = 0
    """Of those, the ones the device answered (applied or refused)."""
    writes_unanswered: int = 0
    """Of those, the ones no attempt got an answer to (the device may or may not have served them)."""


class RequestChannel:
    """Sends requests on a link and resolves them with the matching reply."""

    def __init__(
        self,
        link: Link,
        *,
        attempts: int = RETRY_ATTEMPTS,
        backoff: float = RETRY_BACKOFF,
        margin_s: float = REPLY_MARGIN_S,
        first_sequence: int | None = None,
        damaged_frames: Callable[[], int] = lambda: 0,
    ) -> None:
        self._link = link
        self._damaged_frames = damaged_frames
        self._attempts = attempts
        self._backoff = backoff
        self._margin_s = margin_s
        self._lock = asyncio.Lock()
        self._sequence = secrets.randbelow(SEQUENCE_MODULUS) if first_sequence is None else first_sequence
        self._pending: tuple[int, int, asyncio.Future[Message]] | None = None
        self._error: BaseException | None = None
        self.stats = RequestStats()
        self.rtt = RttEstimator()
        self._reply_bytes = 0
        self.last_request: Message | None = None
        """The request most recently sent (what its caller's reply answers)."""

    def next_sequence(self) -> int:
        """The sequence number the next request will use."""
        return self._sequence

    async def request(self, build: Callable[[int], Message], what: str) -> Message:
        """Build the request with the next sequence number, send it, wait for its reply.

        Every attempt sends the identical frame. Raises :class:`NoAnswer` after the last attempt, or the
        link's error if the device goes away meanwhile.
        """
        async with self._lock:
            if self._error is not None:
                raise self._error
            seq = self._sequence
            self._sequence = (seq + 1) % SEQUENCE_MODULUS
            message = build(seq)
            self.last_request = message
            frame = encode(message)
            reply_address = GENERAL_CALL_ADDRESS if isinstance(message, SyncWrite) else message.address
            loop = asyncio.get_running_loop()
            future: asyncio.Future[Message] = loop.create_future()
            self._pending = (reply_address, seq, future)
            self.stats.requests += 1
            is_write = isinstance(message, WriteRequest | SyncWrite)
            if is_write:
                self.stats.writes += 1
            baudrate = self._link.baudrate
            timeouts = attempt_timeouts(
                reply_timeout_s(baudrate, len(frame), margin_s=self.rtt.margin_s(self._margin_s)),
                self._attempts,
                self._backoff,
            )
            try:
                for attempt, timeout in enumerate(timeouts):
                    if attempt:
                        self.stats.retries += 1
                    sent = loop.time()
                    self._link.write(frame)
                    try:
                        reply = await asyncio.wait_for(asyncio.shield(future), timeout)
                    except TimeoutError:
                        continue
                    if attempt == 0:
                        self.rtt.observe(
                            loop.time() - sent - wire_time_s(len(frame) + self._reply_bytes, baudrate)
                        )
                    if is_write:
                        self.stats.writes_answered += 1
                    return reply
                before = self.stats.requests - 1
                answered = before - self.stats.no_answer
                retried = self.stats.retries - (len(timeouts) - 1)
                self.stats.no_answer += 1
                if is_write:
                    self.stats.writes_unanswered += 1
                raise NoAnswer(
                    message.address,
                    what,
                    len(timeouts),
                    sum(timeouts),
                    answered=answered,
                    requests=before,
                    retries=retried,
                    damaged=self._damaged_frames(),
                )
            finally:
                self._pending = None
                if not future.done():
                    future.cancel()

    def deliver(self, reply: Message) -> None:
        """A reply arrived (called from the link's reader)."""
        pending = self._pending
        if (
            pending is not None
            and pending[0] == reply.address
            and pending[1] == reply.seq
            and not pending[2].done()
        ):
            self._reply_bytes = len(encode(reply))
            pending[2].set_result(reply)
            return
        self.stats.stale_replies += 1

    def fail(self, error: BaseException | None) -> None:
        """The link ended: the request in flight and every later one fail with ``error``."""
        self._error = error if error is not None else LinkClosed(f"link to {self._link.url} is closed")
        if self._pending is not None and not self._pending[2].done():
            self._pending[2].set_exception(self._error)
