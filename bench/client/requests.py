"""Request/reply over a link: a window of requests in flight, each matched by (address, sequence),
retried with the same sequence and the same bytes.

Why a retry needs care: the board keeps, per source and address, only the LAST request's sequence and
reply (the protocol's ReplyCache). A retry is recognised as a retry only while it is still the last
request the board saw for its address; after a later request to the same address, a retry of an earlier
one would be applied again. So a request is retried only while no later request to its address has been
sent; otherwise it ends unanswered (:class:`NoAnswer`) and its caller resolves it from the device's state
(a write read back, a tick grant from TICK + CREDIT_REMAINING). The link keeps frames in order, so by then
the device has either served it or never will. With a window of 1 (the default) every request waits for
its reply before the next is sent, and every request can be retried; telemetry, which needs no request,
flows meanwhile.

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
    overlapped: int = 0
    """Requests sent while an earlier one was still waiting for its reply (0 with a window of 1)."""


class RequestChannel:
    """Sends requests on a link and resolves them with the matching reply; at most ``window`` in flight."""

    def __init__(
        self,
        link: Link,
        *,
        attempts: int = RETRY_ATTEMPTS,
        backoff: float = RETRY_BACKOFF,
        margin_s: float = REPLY_MARGIN_S,
        first_sequence: int | None = None,
        damaged_frames: Callable[[], int] = lambda: 0,
        window: int = 1,
    ) -> None:
        if window < 1 or window > SEQUENCE_MODULUS // 2:
            raise ValueError(f"a request window holds 1 to {SEQUENCE_MODULUS // 2} requests, got {window!r}")
        self._link = link
        self._damaged_frames = damaged_frames
        self._attempts = attempts
        self._backoff = backoff
        self._margin_s = margin_s
        self.window = window
        self._slots = asyncio.Semaphore(window)
        self._sequence = secrets.randbelow(SEQUENCE_MODULUS) if first_sequence is None else first_sequence
        self._pending: dict[tuple[int, int], asyncio.Future[Message]] = {}
        self._latest: dict[int, int] = {}
        """Reply address -> sequence of the last request sent to it (the one the device caches)."""
        self._error: BaseException | None = None
        self.stats = RequestStats()
        self.rtt = RttEstimator()
        self._reply_bytes = 0
        self.last_request: Message | None = None
        """The request most recently sent (what its caller's reply answers)."""

    def next_sequence(self) -> int:
        """The sequence number the next request will use."""
        return self._sequence

    @property
    def in_flight(self) -> int:
        """Requests sent and not yet resolved."""
        return len(self._pending)

    async def request(self, build: Callable[[int], Message], what: str) -> Message:
        """Build the request with the next sequence number, send it, wait for its reply.

        Every attempt sends the identical frame. Raises :class:`NoAnswer` after the last attempt (or when a
        later request to the same address makes a retry unsafe), or the link's error if the device goes
        away meanwhile.
        """
        return await (await self.post(build, what))

    async def post(self, build: Callable[[int], Message], what: str) -> asyncio.Task[Message]:
        """Send the request once a window slot is free and return at once: the task resolves with its reply
        (retrying as :meth:`request` does). Requests are sent in the order they are posted."""
        await self._slots.acquire()
        try:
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
            alone = not self._pending
            if not alone:
                self.stats.overlapped += 1
            self._pending[(reply_address, seq)] = future
            self._latest[reply_address] = seq
            self.stats.requests += 1
            if isinstance(message, WriteRequest | SyncWrite):
                self.stats.writes += 1
            sent = loop.time()
            self._link.write(frame)
        except BaseException:
            self._slots.release()
            raise
        task = asyncio.ensure_future(self._exchange(message, frame, reply_address, future, sent, alone, what))
        # a done callback, not a finally: it also runs for a task cancelled before its first step
        task.add_done_callback(lambda _: self._finish(reply_address, seq, future))
        return task

    def _finish(self, reply_address: int, seq: int, future: asyncio.Future[Message]) -> None:
        """A request ended (answered, unanswered, failed or cancelled): free its window slot."""
        if self._pending.get((reply_address, seq)) is future:
            del self._pending[(reply_address, seq)]
        if not future.done():
            future.cancel()
        self._slots.release()

    async def _exchange(
        self,
        message: Message,
        frame: bytes,
        reply_address: int,
        future: asyncio.Future[Message],
        sent: float,
        alone: bool,
        what: str,
    ) -> Message:
        """Wait for the reply of a request already sent once; retry while that is safe."""
        seq = message.seq
        loop = asyncio.get_running_loop()
        is_write = isinstance(message, WriteRequest | SyncWrite)
        baudrate = self._link.baudrate
        timeouts = attempt_timeouts(
            reply_timeout_s(baudrate, len(frame), margin_s=self.rtt.margin_s(self._margin_s)),
            self._attempts,
            self._backoff,
        )
        attempts = 0
        try:
            for attempt, timeout in enumerate(timeouts):
                if attempt:
                    if self._latest.get(reply_address) != seq:
                        break  # the device caches a later request: a retry would be applied again
                    self.stats.retries += 1
                    sent = loop.time()
                    self._link.write(frame)
                attempts += 1
                try:
                    reply = await asyncio.wait_for(asyncio.shield(future), timeout)
                except TimeoutError:
                    continue
                if attempt == 0 and alone:  # a reply queued behind others says nothing of the latency
                    self.rtt.observe(
                        loop.time() - sent - wire_time_s(len(frame) + self._reply_bytes, baudrate)
                    )
                if is_write:
                    self.stats.writes_answered += 1
                return reply
            before = self.stats.requests - 1
            answered = before - self.stats.no_answer
            retried = self.stats.retries - (attempts - 1)
            self.stats.no_answer += 1
            if is_write:
                self.stats.writes_unanswered += 1
            raise NoAnswer(
                message.address,
                what,
                attempts,
                sum(timeouts[:attempts]),
                answered=answered,
                requests=before,
                retries=retried,
                damaged=self._damaged_frames(),
            )
        finally:
            self._pending.pop((reply_address, seq), None)

    def deliver(self, reply: Message) -> None:
        """A reply arrived (called from the link's reader)."""
        future = self._pending.get((reply.address, reply.seq))
        if future is not None and not future.done():
            self._reply_bytes = len(encode(reply))
            future.set_result(reply)
            return
        self.stats.stale_replies += 1

    def fail(self, error: BaseException | None) -> None:
        """The link ended: the requests in flight and every later one fail with ``error``."""
        self._error = error if error is not None else LinkClosed(f"link to {self._link.url} is closed")
        for future in self._pending.values():
            if not future.done():
                future.set_exception(self._error)
