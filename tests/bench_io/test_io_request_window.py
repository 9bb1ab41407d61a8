"""The request channel's window, on a scripted link: requests overlap up to the window, a retry is sent
only while no later request to the same address would make the device apply it again, and a request
cancelled before it ever ran still frees its slot."""

from __future__ import annotations

import asyncio

import pytest

from bench.client.requests import RequestChannel
from bench.errors import NoAnswer
from bench.transport.link import Link
from protocol.codec import Decoder
from protocol.constants import BRIDGE_ADDRESS
from protocol.messages import Message, ReadReply, ReadRequest, WriteReply, WriteRequest


class ScriptedLink(Link):
    """Records every frame written; the test answers (or not) through the channel."""

    kind = "scripted"

    def __init__(self) -> None:
        super().__init__("scripted://", 1_000_000, listener=None)  # type: ignore[arg-type]
        self.frames: list[Message] = []
        self._decoder = Decoder()

    def write(self, data: bytes) -> None:
        self.frames.extend(self._decoder.feed(data))

    async def close(self) -> None:
        return None


def _grant(seq: int) -> WriteRequest:
    return WriteRequest(BRIDGE_ADDRESS, seq, ((0x20, 15),))


def _channel(window: int) -> tuple[ScriptedLink, RequestChannel]:
    link = ScriptedLink()
    return link, RequestChannel(link, attempts=3, margin_s=0.02, first_sequence=7, window=window)


def test_a_window_keeps_requests_in_flight_and_matches_each_reply() -> None:
    async def go() -> None:
        link, channel = _channel(3)
        tasks = [await channel.post(_grant, "grant") for _ in range(3)]
        assert [f.seq for f in link.frames] == [7, 8, 9] and channel.in_flight == 3
        blocked = asyncio.ensure_future(channel.post(_grant, "grant"))
        await asyncio.sleep(0)
        assert not blocked.done() and len(link.frames) == 3  # the window is full
        for seq in (9, 7, 8):  # answered out of order: each reply finds its request
            channel.deliver(WriteReply(BRIDGE_ADDRESS, seq, 100 + seq))
        assert [(await t).tick for t in tasks] == [107, 108, 109]
        fourth = await blocked
        channel.deliver(WriteReply(BRIDGE_ADDRESS, 10, 110))
        assert (await fourth).tick == 110
        assert channel.stats.overlapped == 2 and channel.stats.retries == 0

    asyncio.run(go())


def test_a_request_is_not_retried_once_a_later_one_went_to_its_address() -> None:
    async def go() -> None:
        link, channel = _channel(2)
        first = await channel.post(_grant, "grant")
        second = await channel.post(_grant, "grant")
        channel.deliver(WriteReply(BRIDGE_ADDRESS, 8, 50))  # the first one's reply is lost
        assert (await second).tick == 50
        with pytest.raises(NoAnswer):
            await first
        assert [f.seq for f in link.frames] == [7, 8]  # no retry of 7: the device would apply it again
        assert channel.stats.retries == 0 and channel.stats.no_answer == 1

    asyncio.run(go())


def test_the_last_request_to_an_address_is_retried_with_the_same_frame() -> None:
    async def go() -> None:
        link, channel = _channel(2)
        task = await channel.post(lambda seq: ReadRequest(BRIDGE_ADDRESS, seq, (0x01,)), "read")
        while len(link.frames) < 2:
            await asyncio.sleep(0.005)
        channel.deliver(ReadReply(BRIDGE_ADDRESS, 7, ((0x01, 3),)))
        assert (await task).as_dict() == {0x01: 3}
        assert link.frames[0] == link.frames[1] and channel.stats.retries == 1

    asyncio.run(go())


def test_a_request_cancelled_before_it_ran_frees_its_slot() -> None:
    async def go() -> None:
        _, channel = _channel(1)
        task = await channel.post(_grant, "grant")
        task.cancel()  # before its first step
        with pytest.raises(asyncio.CancelledError):
            await task
        after = await asyncio.wait_for(channel.post(_grant, "grant"), 1.0)
        channel.deliver(WriteReply(BRIDGE_ADDRESS, 8, 9))
        assert (await after).tick == 9 and channel.in_flight == 0

    asyncio.run(go())
