"""Retried requests are answered from the cache and not applied twice."""

from __future__ import annotations

from protocol.messages import ReadRequest, SyncWrite, WriteRequest
from protocol.reply_cache import ReplyCache, fingerprint


class Board:
    """A toy device that counts how often a write is applied, using the cache as firmware would."""

    def __init__(self) -> None:
        self.cache: ReplyCache[str] = ReplyCache()
        self.applied = 0

    def handle(self, request: WriteRequest) -> str:
        cached = self.cache.lookup(request)
        if cached is not None:
            return cached
        self.applied += 1
        reply = f"ack {request.seq} #{self.applied}"
        self.cache.store(request, reply)
        return reply


def test_a_retry_gets_the_same_reply_without_being_applied_again() -> None:
    board = Board()
    request = WriteRequest(0x10, 5, [(0x13, 12_000)])
    first = board.handle(request)
    again = board.handle(WriteRequest(0x10, 5, [(0x13, 12_000)]))  # the same bytes, resent
    assert again == first and board.applied == 1 and board.cache.hits == 1


def test_a_new_sequence_or_different_bytes_is_a_new_request() -> None:
    board = Board()
    board.handle(WriteRequest(0x10, 5, [(0x13, 12_000)]))
    board.handle(WriteRequest(0x10, 6, [(0x13, 12_000)]))  # next seq
    board.handle(WriteRequest(0x10, 6, [(0x13, 13_000)]))  # same seq, other content: host reused it
    assert board.applied == 3 and board.cache.hits == 0
    board.handle(WriteRequest(0x10, 5, [(0x13, 12_000)]))  # an old request, no longer the last one
    assert board.applied == 4


def test_entries_are_per_address_and_per_source() -> None:
    cache: ReplyCache[bytes] = ReplyCache()
    to_a, to_b = ReadRequest(0x10, 1, [0x10]), ReadRequest(0x11, 1, [0x10])
    cache.store(to_a, b"a")
    cache.store(to_b, b"b")
    assert cache.lookup(to_a) == b"a" and cache.lookup(to_b) == b"b"
    assert cache.lookup(to_a, source=1) is None
    sync = SyncWrite(0x00, 1, 0, [(0x10, 0x13, 1)])
    cache.store(sync, b"s")
    assert cache.lookup(sync) == b"s"
    cache.forget(0x10)
    assert cache.lookup(to_a) is None and cache.lookup(to_b) == b"b"
    cache.clear()
    assert cache.lookup(to_b) is None


def test_fingerprint_is_length_and_frame_crc() -> None:
    a = WriteRequest(0x10, 5, [(0x13, 1)])
    b = WriteRequest(0x10, 5, [(0x13, 2)])
    assert fingerprint(a) == fingerprint(WriteRequest(0x10, 5, [(0x13, 1)]))
    assert fingerprint(a) != fingerprint(b)
    assert fingerprint(a)[0] == 4 + 5 + 2  # header, one (register, value) pair, CRC
