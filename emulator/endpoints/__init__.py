"""The emulator's endpoints: the pty and the TCP listeners, byte pacing, latency and link faults, and who of
the hosts on them holds the bridge.

Public API: :class:`PtyEndpoint` (a link itself) and :class:`TcpEndpoint` (a listener whose every client
is a link), both with ``open()``, ``close()``, ``url``, ``poll_input()``, ``set_faults(drop_ppm, ber_ppm,
latency_us)``; a link's ``send(frames, telemetry) -> dropped``; :class:`HostArbiter` (the one holder of
the bridge and its observers); :class:`LinkOptions`, :class:`EndpointError`, and the pure parts:
:class:`LinkFaultInjector`, :class:`LinePacer`, :class:`Outbox`, :class:`FrameSplitter`,
:class:`ObserverSession`, :func:`is_telemetry_frame`.
"""

from __future__ import annotations

from emulator.endpoints.arbiter import HostArbiter
from emulator.endpoints.errors import EndpointError
from emulator.endpoints.framekind import is_telemetry_frame
from emulator.endpoints.frames import FrameSplitter
from emulator.endpoints.link import Link, LinkOptions
from emulator.endpoints.linkfaults import LinkFaultInjector
from emulator.endpoints.observer import ObserverSession
from emulator.endpoints.outbox import Outbox
from emulator.endpoints.pacing import LinePacer
from emulator.endpoints.pty import PtyEndpoint
from emulator.endpoints.tcp import TcpEndpoint

__all__ = [
    "EndpointError",
    "FrameSplitter",
    "HostArbiter",
    "LinePacer",
    "Link",
    "LinkFaultInjector",
    "LinkOptions",
    "ObserverSession",
    "Outbox",
    "PtyEndpoint",
    "TcpEndpoint",
    "is_telemetry_frame",
]
