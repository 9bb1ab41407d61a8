"""Cutting one link's byte stream into whole frames, so that the emulator can decide per frame who it is for.

Frames are COBS with a 0x00 delimiter (docs/protocol.md): a frame ends at the first zero byte. The splitter
keeps the undelimited tail of a link until its delimiter arrives and hands out each frame whole, delimiter
included, so that two links' bytes never interleave inside the bridge's decoder. A lone delimiter (an empty
frame, which a host sends to flush a receiver) is no frame and is dropped here. A run longer than the
longest frame is not kept: it comes out as :data:`OVERSIZE`, a frame the decoder counts as oversize.
"""

from __future__ import annotations

from typing import Final

from protocol.codec import DELIMITER
from protocol.constants import MAX_ENCODED_FRAME

OVERSIZE: Final = b"\xff" * MAX_ENCODED_FRAME + DELIMITER
"""What an overlong run becomes: one frame too long to decode (the decoder reports it as oversize)."""

_ZERO = DELIMITER[0]


class FrameSplitter:
    """Whole frames out of any chunking of one link's bytes (see the module doc)."""

    __slots__ = ("_discarding", "_partial")

    def __init__(self) -> None:
        self._partial = bytearray()
        self._discarding = False

    def feed(self, data: bytes) -> list[bytes]:
        """The frames ``data`` completes, each ending with its delimiter, in order."""
        frames: list[bytes] = []
        partial = self._partial
        start = 0
        while True:
            end = data.find(_ZERO, start)
            if end < 0:
                self._hold(data[start:])
                return frames
            if self._discarding or len(partial) + end - start > MAX_ENCODED_FRAME:
                frames.append(OVERSIZE)
                partial.clear()
                self._discarding = False
            elif partial:
                partial += data[start : end + 1]
                frames.append(bytes(partial))
                partial.clear()
            elif end > start:
                frames.append(data[start : end + 1])
            start = end + 1

    def _hold(self, tail: bytes) -> None:
        if self._discarding or not tail:
            return
        if len(self._partial) + len(tail) > MAX_ENCODED_FRAME:
            self._partial.clear()
            self._discarding = True
            return
        self._partial += tail

    def reset(self) -> None:
        """Forget a partial frame (the link was handed to someone else, or closed)."""
        self._partial.clear()
        self._discarding = False
