"""The emulator's endpoints, keyed by URL scheme: one module per scheme, as pyserial keeps its URL handlers.

An endpoint module defines a class with ``from_url(url, on_bytes, options)`` (``url`` split by
:func:`urllib.parse.urlsplit`) and the :class:`Endpoint` methods, and decorates it with
:func:`register` under its scheme. The emulator opens whatever URLs its configuration lists
(``--listen rfc2217://127.0.0.1:0``; ``--pty``/``--link``/``--tcp`` are shorthands for ``pty://`` and
``tcp://`` URLs) through :func:`open_endpoint`, and names no concrete endpoint but the observer endpoint
it always opens (a loopback TCP listener whose clients only observe). As pyserial finds
``serial.urlhandler.protocol_<scheme>``, the scheme ``<scheme>://`` is served by the module
``emulator/endpoints/<scheme>.py``, imported when a URL first names it: a new transport is that one file
(docs/architecture.md, "Add a transport").
"""

from __future__ import annotations

import importlib
import pkgutil
import urllib.parse
from collections.abc import Callable
from typing import Protocol, TypeVar

from emulator.endpoints.errors import EndpointError
from emulator.endpoints.link import Link, LinkBytes, LinkOptions


class Endpoint(Protocol):
    """What the emulator's app needs of an endpoint, whatever its scheme."""

    name: str
    on_client_gone: Callable[[Link], None] | None
    """Called with a client's link when that host went away (the bridge is free at once if it held it)."""
    on_baud_change: Callable[[Link, int], None] | None
    """Called with a client's link and the bit rate it set, on a scheme that carries one (rfc2217)."""

    def open(self) -> None:
        """Start listening (raises :class:`EndpointError` naming the address when it cannot)."""

    def close(self) -> None:
        """Stop listening and let every client go."""

    @property
    def url(self) -> str:
        """What a host passes to pyserial to reach this endpoint."""

    @property
    def device(self) -> str:
        """What ``--json`` announces under the scheme's name (the pty's slave path; else :attr:`url`)."""

    @property
    def link(self) -> str | None:
        """A stable symlink to the endpoint, if it publishes one (the pty's ``--link``)."""

    @property
    def pending_bytes(self) -> int:
        """Bytes queued for the endpoint's hosts and not yet taken by the kernel."""

    def poll_input(self) -> bool:
        """Read every host's pending bytes without waiting; True if any were read."""

    def set_faults(self, drop_ppm: int, ber_ppm: int, latency_us: int) -> None:
        """The fixture's link-fault settings."""


class EndpointClass(Protocol):
    """An endpoint class as the registry holds it: ``from_url`` builds one (on the running loop), and
    ``check_url`` refuses a bad address before anything starts (raising :class:`EndpointError`)."""

    def check_url(self, url: urllib.parse.SplitResult) -> None: ...

    def from_url(
        self, url: urllib.parse.SplitResult, on_bytes: LinkBytes, options: LinkOptions
    ) -> Endpoint: ...


SCHEMES: dict[str, EndpointClass] = {}
"""URL scheme -> endpoint class (filled by :func:`register` as the endpoint modules are imported)."""

E = TypeVar("E")


def register(scheme: str) -> Callable[[E], E]:
    """Class decorator: serve ``scheme://`` URLs with this endpoint class."""

    def add(cls: E) -> E:
        if scheme in SCHEMES:
            raise ValueError(f"endpoint scheme {scheme!r} is registered twice")
        SCHEMES[scheme] = cls  # type: ignore[assignment]
        return cls

    return add


def split_url(url: str) -> urllib.parse.SplitResult:
    """``url`` split, its scheme checked against the registry; :class:`EndpointError` if it is unknown."""
    if "://" not in url:
        raise EndpointError(f"{url!r}: not an endpoint URL (scheme://address; known: {known_schemes()})")
    try:
        parts = urllib.parse.urlsplit(url)
    except ValueError as error:
        raise EndpointError(f"{url!r}: {error}") from error
    if parts.scheme not in SCHEMES and parts.scheme.isidentifier():
        try:
            importlib.import_module(f"{__package__}.{parts.scheme}")
        except ModuleNotFoundError as error:
            if error.name != f"{__package__}.{parts.scheme}":
                raise  # the module exists and lacks something it imports: not an unknown scheme
    if parts.scheme not in SCHEMES:
        raise EndpointError(f"{url!r}: unknown endpoint scheme {parts.scheme!r} (known: {known_schemes()})")
    return parts


def check_url(url: str) -> None:
    """Refuse ``url`` (:class:`EndpointError`, naming it) unless a registered endpoint can serve it."""
    parts = split_url(url)
    SCHEMES[parts.scheme].check_url(parts)


def known_schemes() -> str:
    """The schemes the endpoint modules register, for messages (imports every module of the package)."""
    package = importlib.import_module(__package__)
    for module in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f"{__package__}.{module.name}")
    return ", ".join(sorted(SCHEMES))


def open_endpoint(url: str, on_bytes: LinkBytes, options: LinkOptions) -> Endpoint:
    """Build the endpoint of ``url`` (not yet open: call its ``open()`` on the running loop);
    ``on_bytes(link, data)`` gets each host's bytes with the link they came on (the endpoint itself for a
    single-link endpoint such as the pty, one client's link for a listener)."""
    parts = split_url(url)
    return SCHEMES[parts.scheme].from_url(parts, on_bytes, options)


def host_and_port(url: urllib.parse.SplitResult, default_host: str) -> tuple[str, int]:
    """(host, port) of a listener URL such as ``tcp://127.0.0.1:5555``; port 0 = any free port."""
    try:
        port = url.port
        url.hostname  # noqa: B018 (parses the host: a bad IPv6 literal raises here)
    except ValueError as error:
        raise EndpointError(f"{url.geturl()!r}: {error}") from error
    if port is None:
        raise EndpointError(f"{url.geturl()!r}: give a port (0 = any free port)")
    return url.hostname or default_host, port
