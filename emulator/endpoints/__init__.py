"""The emulator's endpoints, one module per URL scheme (pty, tcp, rfc2217), with byte pacing, latency and
link faults.

Public API: :func:`open_endpoint` (any registered URL), :data:`SCHEMES`, the :class:`Endpoint` interface
(``open()``, ``close()``, ``url``, ``pending_bytes``, ``send(frames, telemetry) -> dropped``,
``poll_input()``, ``set_faults(drop_ppm, ber_ppm, latency_us)``), the endpoint classes
:class:`PtyEndpoint`, :class:`TcpEndpoint`, :class:`Rfc2217Endpoint`, :class:`LinkOptions`,
:class:`EndpointError`, and the pure parts: :class:`LinkFaultInjector`, :class:`LinePacer`,
:class:`Outbox`, :func:`is_telemetry_frame`.

The scheme ``<scheme>://`` is served by the module ``emulator/endpoints/<scheme>.py``
(docs/architecture.md, "Add a transport"); the three below are imported here for the classes they export.
"""

from __future__ import annotations

from emulator.endpoints.errors import EndpointError
from emulator.endpoints.framekind import is_telemetry_frame
from emulator.endpoints.link import Link, LinkOptions
from emulator.endpoints.linkfaults import LinkFaultInjector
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
    "LinePacer",
    "Link",
    "LinkFaultInjector",
    "LinkOptions",
    "Outbox",
    "PtyEndpoint",
    "Rfc2217Endpoint",
    "TcpEndpoint",
    "is_telemetry_frame",
    "open_endpoint",
    "split_url",
]
