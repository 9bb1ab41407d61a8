"""How the dashboard reaches its boards again after losing them: a port reopened, an emulator restarted.

A :class:`Connector` (re)opens one :class:`bench.client.BoardClient` - always the same object, so what holds
it (the page's commands) keeps working across reconnects. :class:`PortConnector` reopens a port by its
URL: a USB adapter plugged back in, or an emulator started again on the same ``--link`` symlink.
:class:`BuiltinConnector` owns the built-in emulator the dashboard started and starts a new one when the
old one has died. :func:`retryable` says which failures are the link's, to ride out with backoff
(:class:`bench.mqtt.backoff.Backoff`), rather than a mistake to stop at.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Protocol

from bench.client import BoardClient
from bench.errors import DeviceError, LinkError, UsageError
from bench.launcher import EmulatorHandle, EmulatorStartError, launch_emulator
from bench.workflows.session import EmulatorOptions
from protocol.constants import ACTUATOR_ADDRESS_MAX, ACTUATOR_ADDRESS_MIN, DEFAULT_BAUD, ErrorCode

RECONNECT_INITIAL_S: Final = 0.25
RECONNECT_MAX_S: Final = 5.0
"""Reconnect delays: from a quarter second, doubling, at most 5 s apart (a replugged adapter is back
within a few seconds of its device file)."""

ABSENT: Final = frozenset({ErrorCode.NO_SUCH_BOARD, ErrorCode.BUS_TIMEOUT})
"""The bridge's answers for an address where no board is."""


class Connector(Protocol):
    """Opens ``client`` on the boards (again); says where in :attr:`label`."""

    label: str

    async def open(self, client: BoardClient) -> None: ...

    async def close(self) -> None: ...


@dataclass
class PortConnector:
    """A port by its URL (a device file, a ``--link`` symlink, a ``socket://`` address)."""

    url: str
    baudrate: int = DEFAULT_BAUD

    @property
    def label(self) -> str:
        return self.url

    async def open(self, client: BoardClient) -> None:
        await client.close()
        await client.open(self.url, self.baudrate)

    async def close(self) -> None:
        return None


@dataclass
class BuiltinConnector:
    """The built-in emulator this dashboard starts (and starts again when it has died)."""

    options: EmulatorOptions
    baudrate: int = DEFAULT_BAUD
    handle: EmulatorHandle | None = None
    starts: int = 0
    _label: str = field(default="built-in emulator", init=False)

    @property
    def label(self) -> str:
        return self._label

    async def open(self, client: BoardClient) -> None:
        await client.close()
        if self.handle is None or self.handle.returncode is not None:
            if self.handle is not None:
                await self.handle.stop()
            emu = self.options
            self.handle = await launch_emulator(
                plant=emu.plant,
                boards=emu.boards,
                seed=emu.seed,
                speed=emu.speed,
                extra_args=emu.extra_args(),
            )
            self.starts += 1
            self._label = f"built-in emulator (pid {self.handle.pid})"
        await client.open(self.handle.url, self.baudrate)

    async def close(self) -> None:
        if self.handle is not None:
            await self.handle.stop()


def retryable(exc: BaseException) -> bool:
    """True for a failure of the link or of the boards' presence (ride it out), not of a mistake."""
    if isinstance(exc, UsageError):
        return False
    return isinstance(exc, LinkError | DeviceError | EmulatorStartError | OSError | TimeoutError)


async def scan_boards(client: BoardClient) -> list[int]:
    """Every actuator board that answers an identify on the bridge's bus (0x08..0x77)."""
    found = []
    for address in range(ACTUATOR_ADDRESS_MIN, ACTUATOR_ADDRESS_MAX + 1):
        try:
            await client.identify(address)
        except DeviceError as exc:
            if exc.code in ABSENT:
                continue
            raise
        found.append(address)
    return found
