"""The emulator's endpoints, one module per URL scheme (pty, tcp, rfc2217), with byte pacing, latency and
link faults, and who of the hosts on them holds the bridge.

Public API: :func:`open_endpoint` (any registered URL), :data:`SCHEMES`, the :class:`Endpoint` interface
(``open()``, ``close()``, ``url``, ``pending_bytes``, ``poll_input()``, ``set_faults(drop_ppm, ber_ppm,
latency_us)``), the endpoint classes :class:`PtyEndpoint` (a link itself), :class:`TcpEndpoint` and
:class:`Rfc2217Endpoint` (listeners whose every client is a link); a link's ``send(frames, telemetry) ->
dropped``; :class:`HostArbiter` (the one holder of the bridge and its observers); :class:`LinkOptions`,
:class:`EndpointError`, and the pure parts: :class:`LinkFaultInjector`, :class:`LinePacer`,
:class:`Outbox`, :class:`FrameSplitter`, :class:`ObserverSession`, :func:`is_telemetry_frame`.

The scheme ``<scheme>://`` is served by the module ``emulator/endpoints/<scheme>.py``
(docs/architecture.md, "Add a transport"); the three below are imported here for the classes they export.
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
from emulator.endpoints.registry import SCHEMES, Endpoint, open_endpoint, split_url
from emulator.endpoints.rfc2217 import Rfc2217Endpoint
from emulator.endpoints.tcp import TcpEndpoint

__all__ = [
    "SCHEMES",
    "Endpoint",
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
    "Rfc2217Endpoint",
    "TcpEndpoint",
    "is_telemetry_frame",
    "open_endpoint",
    "split_url",
]
