"""The answer a link gets while another host holds the bridge: OTHER_HOST to each of its requests.

One host at a time holds the emulator's bridge (docs/protocol.md, "Ownership"). A second host's requests
are decoded here, only to be answered with ``ErrorReply(OTHER_HOST)`` echoing their address and sequence
number, so its program says "another host is connected" instead of timing out; nothing of them is served
and they feed no watchdog.
"""

from __future__ import annotations

from protocol.codec import Decoder, FrameError, encode
from protocol.constants import GENERAL_CALL_ADDRESS, REQUEST_TYPES, ErrorCode
from protocol.messages import ErrorReply, SyncWrite


class OtherHostRefusal:
    """Decodes one refused link's bytes and builds its OTHER_HOST replies."""

    def __init__(self) -> None:
        self._decoder = Decoder(accept=REQUEST_TYPES)
        self.refused = 0
        """Requests answered OTHER_HOST so far."""

    def replies(self, data: bytes) -> list[bytes]:
        """The encoded OTHER_HOST replies to every request completed by ``data``."""
        out = []
        for event in self._decoder.feed(data):
            if isinstance(event, FrameError):
                continue
            address = GENERAL_CALL_ADDRESS if isinstance(event, SyncWrite) else event.address
            out.append(encode(ErrorReply(address, event.seq, ErrorCode.OTHER_HOST)))
            self.refused += 1
        return out
