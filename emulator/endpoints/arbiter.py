"""One host in charge of the bridge, any number watching: who each frame from each link is for.

The emulator has several links (its pty, every TCP client, every client of its observer endpoint); the
bridge's firmware, like a real bridge's, has one host. The arbiter decides per frame (docs/protocol.md,
"Ownership"):

- the **holder** is the link whose frames the bridge serves and to which it sends what it produces
  (replies, the telemetry stream it was configured for). A link becomes the holder with its first frame
  that *commands* (:func:`emulator.endpoints.observer.is_command`: a write, a SyncWrite, a StreamConfig, a
  KeepAlive listing boards) while no other link holds the bridge. Bytes that are no frame (a lone 0x00,
  garbage) and requests that only read claim nothing;
- the bridge is held while its holder has sent a frame within HOST_HOLD_TIMEOUT_MS and is still connected
  (a TCP client that disconnects frees it at once; a pty has no disconnect, so its holder's claim clears
  HOST_HOLD_TIMEOUT_MS after its last frame);
- while the bridge is free, every link's frames go to the bridge, as they would to a real one: a host
  reading before it commands is served by the firmware (its identify replaces the reply cache's entry
  for that address, as the bench's client expects);
- while another link holds it, a link is an **observer**: its reads are answered from the devices without
  reaching the firmware, its commands are answered OTHER_HOST (:mod:`emulator.endpoints.observer`);
- clients of the observer endpoint are observers always, and may have a telemetry stream of their own.

When the holder changes, the bridge is sent one IdentifyRequest of its own (its answer dropped): it clears
the bridge's retry entry of the general call, so the new host's first SyncWrite can never be taken for a
retry of the old host's last one. Frames are handed to the bridge whole (:mod:`emulator.endpoints.frames`),
so two links' bytes never mix in its decoder.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from typing import Protocol

from emulator.endpoints.frames import FrameSplitter
from emulator.endpoints.observer import DeviceView, ObserverSession, is_command
from protocol.codec import Decoder, FrameError, encode
from protocol.constants import BRIDGE_ADDRESS, HOST_HOLD_TIMEOUT_MS, REQUEST_TYPES
from protocol.messages import ErrorReply, IdentifyRequest, Message

HOLD_S: float = HOST_HOLD_TIMEOUT_MS / 1e3
"""How long a silent holder keeps the bridge (s)."""

log = logging.getLogger(__name__)


class BridgeInput(Protocol):
    """The bridge as the arbiter drives it (the Python and the C bridge)."""

    def receive_bytes(self, data: bytes) -> None: ...
    def take_outgoing(self) -> list[bytes]: ...


class LinkOut(Protocol):
    """A link as the arbiter sends to it."""

    name: str
    observer_only: bool

    @property
    def is_open(self) -> bool: ...
    def send(self, frames: list[bytes], telemetry: list[bool]) -> int: ...


class _LinkState:
    __slots__ = ("decoder", "refusal_logged", "session", "splitter")

    def __init__(self, devices: DeviceView, observer_only: bool) -> None:
        self.splitter = FrameSplitter()
        self.decoder = Decoder(accept=REQUEST_TYPES)
        self.session = ObserverSession(devices, own_stream=observer_only)
        self.refusal_logged = False


class HostArbiter:
    """The holder of the bridge and the observers of one emulator (see the module doc).

    ``classify``: frames of the bridge's output -> which are telemetry (for the links' drop policy).
    ``now``: host monotonic seconds.
    """

    def __init__(
        self,
        bridge: BridgeInput,
        devices: DeviceView,
        classify: Callable[[list[bytes]], list[bool]],
        *,
        now: Callable[[], float] = time.monotonic,
        hold_s: float = HOLD_S,
    ) -> None:
        self._bridge = bridge
        self._devices = devices
        self._classify = classify
        self._now = now
        self._hold_s = hold_s
        self._links: dict[int, tuple[LinkOut, _LinkState]] = {}
        self.holder: LinkOut | None = None
        self._spoke_s = 0.0
        self.telemetry_dropped = 0
        """Telemetry frames the holder's link could not take (the bridge's TELEMETRY_DROPPED)."""

    # ------------------------------------------------------------------ state
    def _state(self, link: LinkOut) -> _LinkState:
        entry = self._links.get(id(link))
        if entry is None or entry[0] is not link:
            entry = (link, _LinkState(self._devices, link.observer_only))
            self._links[id(link)] = entry
        return entry[1]

    def held_by_other(self, link: LinkOut) -> bool:
        """True when a link other than ``link`` holds the bridge now."""
        holder = self.holder
        return (
            holder is not None
            and holder is not link
            and holder.is_open
            and self._now() - self._spoke_s < self._hold_s
        )

    # ------------------------------------------------------------------ input
    def receive(self, link: LinkOut, data: bytes) -> None:
        """Bytes from ``link``, in any chunking: each whole frame served, answered or refused."""
        state = self._state(link)
        for frame in state.splitter.feed(data):
            if link is self.holder and not link.observer_only:
                self._spoke_s = self._now()
                self._to_bridge(link, frame)
                continue
            events = state.decoder.feed(frame)
            event = events[0] if events else None
            if link.observer_only or self.held_by_other(link):
                self._observe(link, state, event)
                continue
            if event is not None and not isinstance(event, FrameError) and is_command(event):
                self._take(link)
                self._spoke_s = self._now()
            self._to_bridge(link, frame)

    def _observe(self, link: LinkOut, state: _LinkState, event: Message | FrameError | None) -> None:
        if event is None:
            return
        if isinstance(event, FrameError):
            code = event.reply_code
            if code is not None and event.address is not None and event.seq is not None:
                link.send([encode(ErrorReply(event.address, event.seq, code))], [False])
            return
        refused = state.session.refused
        link.send([state.session.answer(event)], [False])
        if state.session.refused != refused and not state.refusal_logged:
            state.refusal_logged = True
            if link.observer_only:
                log.info("%s (an observer) sent a command: answered OTHER_HOST", link.name)
            else:
                log.warning(
                    "%s sent a command while %s holds the bridge: its commands are answered "
                    "OTHER_HOST, its reads are served",
                    link.name,
                    self.holder.name if self.holder is not None else "another link",
                )

    def _take(self, link: LinkOut) -> None:
        previous = self.holder
        if previous is link:
            return
        self.dispatch()  # what the bridge made before belongs to the previous holder
        self._bridge.receive_bytes(encode(IdentifyRequest(BRIDGE_ADDRESS, 0)))
        self._bridge.take_outgoing()  # the takeover's own identify: its answer is nobody's
        if previous is not None:
            silent = self._now() - self._spoke_s
            state = "left" if not previous.is_open else f"was silent {silent:.1f} s"
            log.info("%s now holds the bridge (%s %s)", link.name, previous.name, state)
        else:
            log.info("%s holds the bridge", link.name)
        self.holder = link
        self._state(link).refusal_logged = False

    def _to_bridge(self, link: LinkOut, frame: bytes) -> None:
        if link is not self.holder:
            self.dispatch()  # the holder's pending frames first: the reply to come is this link's
        self._bridge.receive_bytes(frame)
        if link is not self.holder:
            self._send_bridge_output(link)

    def link_gone(self, link: LinkOut) -> None:
        """``link`` disconnected: forget it; the bridge is free at once if it held it."""
        self._links.pop(id(link), None)
        if self.holder is link:
            log.info("%s left: the bridge is free", link.name)
            self.holder = None

    # ------------------------------------------------------------------ output
    def dispatch(self) -> None:
        """Send what the bridge has produced to its holder (nowhere when none; counted when refused)."""
        holder = self.holder
        if holder is None or not holder.is_open:
            self._bridge.take_outgoing()
            return
        self._send_bridge_output(holder)

    def _send_bridge_output(self, link: LinkOut) -> None:
        frames = self._bridge.take_outgoing()
        if frames:
            self.telemetry_dropped += link.send(frames, self._classify(frames))

    def after_tick(self, tick: int) -> None:
        """The tick with index ``tick`` has run: each observer stream due sends its frames."""
        for link, state in self._links.values():
            if state.session.streaming and link.is_open:
                frames = state.session.telemetry(tick)
                if frames:
                    link.send(frames, [True] * len(frames))  # an observer's loss is its own

    @property
    def any_streaming(self) -> bool:
        """True when some observer has a telemetry stream of its own (the clock then calls after_tick)."""
        return any(state.session.streaming for _, state in self._links.values())

    def links(self) -> Iterable[LinkOut]:
        """Every link that has spoken and not left."""
        return [link for link, _ in self._links.values()]
