"""One way to get a board: a client on a port, or on a freshly started built-in emulator.

The command line, the synchronous facade (:mod:`bench.sync`) and campaigns all open their boards here, so
connecting, starting the emulator when no port is given and stopping it afterwards are written once.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.client import BoardClient
from bench.launcher import DEFAULT_PLANT, DEFAULT_SEED, DEFAULT_SPEED, EmulatorHandle, launch_emulator
from protocol.constants import DEFAULT_BAUD

LINEAR_PLANT_REGISTERS: Mapping[str, float] = {"FORCE_LIMIT": 0.0, "PWM_DEADZONE": 0.0}
"""Board settings for runs on the built-in emulator's linear plant (as the simulation column of
bench/campaigns/paper.toml): its eq (7) force output reaches hundreds of newtons with the rod free, so the
force limit is off, and it has no valve dead zone to compensate."""


@dataclass(frozen=True)
class EmulatorOptions:
    """The built-in emulator to start when no port is given: plant kind, actuator boards, seed, device-time
    speed (a factor or ``"max"``, lockstep) and an optional plant parameter file (docs/plant.md)."""

    plant: str = DEFAULT_PLANT
    boards: int = 1
    seed: int = DEFAULT_SEED
    speed: str | float = DEFAULT_SPEED
    plant_params: Path | str | None = None

    def extra_args(self) -> tuple[str, ...]:
        """Emulator command-line arguments beyond plant, boards, seed and speed."""
        return ("--plant-params", str(self.plant_params)) if self.plant_params else ()


@dataclass(frozen=True)
class SessionOptions:
    """Where the board is: ``port`` (any pyserial URL) at ``baudrate``, or, without a port, the built-in
    emulator ``emulator`` describes."""

    port: str | None = None
    baudrate: int = DEFAULT_BAUD
    emulator: EmulatorOptions = field(default_factory=EmulatorOptions)

    @property
    def builtin(self) -> bool:
        """True when the session starts the built-in emulator."""
        return self.port is None


@dataclass(frozen=True)
class Session:
    """An open board connection, and the emulator behind it when the session started one."""

    client: BoardClient
    emulator: EmulatorHandle | None = None


def plant_settings(options: SessionOptions) -> dict[str, float]:
    """Registers a run writes because of the plant it runs on: only the built-in emulator's linear plant
    needs any (:data:`LINEAR_PLANT_REGISTERS`); a real board is left as its user configured it."""
    if options.builtin and options.emulator.plant == "linear":
        return dict(LINEAR_PLANT_REGISTERS)
    return {}


@contextlib.asynccontextmanager
async def open_session(options: SessionOptions, **client_options: Any) -> AsyncIterator[Session]:
    """``async with open_session(options) as session:`` a :class:`BoardClient` on ``options.port``, or on a
    freshly started built-in emulator (stopped afterwards, also when connecting fails).
    ``client_options`` go to :meth:`BoardClient.connect`."""
    handle: EmulatorHandle | None = None
    url = options.port
    if url is None:
        emu = options.emulator
        handle = await launch_emulator(
            plant=emu.plant, boards=emu.boards, seed=emu.seed, speed=emu.speed, extra_args=emu.extra_args()
        )
        url = handle.url
    try:
        client = await BoardClient.connect(url, options.baudrate, **client_options)
        try:
            yield Session(client=client, emulator=handle)
        except BaseException:
            await idle_after_interruption(client)
            raise
        finally:
            await client.close()
    finally:
        if handle is not None:
            await handle.stop()


IDLE_ON_EXIT_TIMEOUT_S: float = 2.0
"""Longest wait for the boards to be put idle when a session ends by an error or an interruption."""


async def idle_after_interruption(client: BoardClient) -> None:
    """A session that ends by an error or Ctrl-C puts the boards it commanded idle at once (shielded from
    the cancellation that ended it), so they are left idle and fault-free rather than tripped later by
    their watchdogs (docs/protocol.md, "Ownership")."""

    if client.observer or not client.commanded_boards or not client.is_open:
        return
    task = asyncio.ensure_future(client.idle_commanded())
    try:
        await asyncio.wait_for(asyncio.shield(task), IDLE_ON_EXIT_TIMEOUT_S)
    except (TimeoutError, asyncio.CancelledError, Exception):
        task.cancel()
