"""Where a program that only watches connects: an emulator's observer endpoint, or the port itself.

An emulator always listens on an observer endpoint (its announcement's ``observe`` URL,
:mod:`emulator.endpoints.arbiter`): a client there reads registers and has a telemetry stream of its own
while another program holds the boards through the emulator's pty or TCP port, and it can never command.
A real serial port has one opener: an observer opens it itself only when no other program holds it, and
otherwise watches through the holding program's fan-out (``monitor --mqtt``, the dashboard).
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.client.holders import emulator_of
from bench.transport.opening import url_scheme


@dataclass(frozen=True, slots=True)
class ObserverTarget:
    """What an observer of ``asked`` opens: ``url``; ``own_stream`` when it may configure a telemetry stream
    there without touching the holder's (an observer endpoint, or a device it opens alone)."""

    asked: str
    url: str
    own_stream: bool
    emulator: bool

    def describe(self) -> str:
        if self.url != self.asked:
            return f"observing {self.asked} through the emulator's observer endpoint {self.url}"
        return f"observing {self.url}"


def observer_target(url: str) -> ObserverTarget:
    """The observer endpoint of the emulator ``url`` reaches, else ``url`` itself. On a ``socket://`` URL
    no running emulator of this machine announced (a remote emulator, a serial server) the stream is the
    holder's: the observer then reads registers instead of configuring one."""
    info = emulator_of(url)
    observe = info.get("observe") if info is not None else None
    if isinstance(observe, str):
        return ObserverTarget(url, observe, own_stream=True, emulator=True)
    return ObserverTarget(url, url, own_stream=url_scheme(url) == "", emulator=info is not None)
