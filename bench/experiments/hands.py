"""Who carries out fixture steps: the emulator's fixture device, or the operator at real hardware.

Both remember the fixture state they last established, so a step that changes nothing (e.g. "no mass, rod
free" when that is already so) costs nothing, and the operator is only asked for real changes.

Before each run the executor asks the hands for a defined start (:meth:`FixtureHands.reset`): the emulator's
fixture puts the plant and the board back to their power-up state, so that a run's result does not depend
on what ran before it; at real hardware the run's own settle phase is the defined start. A run that hangs a
mass first asks how the cylinder is mounted (:meth:`FixtureHands.mounting`): on a horizontal rod gravity
does not act along it and the mass experiment is refused before anything moves (:func:`check_mounting`).
"""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Awaitable, Callable
from typing import Protocol

from bench.client import BoardClient
from bench.errors import UsageError
from bench.experiments.plan import Fixture, Plan
from protocol.constants import Mounting

Ask = Callable[[str], Awaitable[None]]
"""Show the operator an instruction and return once they confirm it is done."""


class FixtureHands(Protocol):
    """Carries out a :class:`Fixture` step on one board; returns once it is in effect."""

    simulated: bool
    """True when the steps happen at exact device ticks (emulator), False when a person does them."""

    async def apply(self, step: Fixture) -> bool:
        """Do the step; True if anything had to change."""
        ...

    async def reset(self) -> bool:
        """Bring plant and board to their power-up state if these hands can; True if they did."""
        ...

    async def mounting(self) -> Mounting | None:
        """How the cylinder is mounted, or None when nothing reports it (real hardware)."""
        ...


class MountingError(UsageError):
    """An experiment needs gravity along the rod and the cylinder is not mounted so."""


async def check_mounting(hands: FixtureHands, plan: Plan, experiment: str) -> Mounting | None:
    """How the cylinder is mounted (None: nothing reports it); refuses (:class:`MountingError`) a plan that
    hangs a mass on a cylinder mounted horizontally."""
    mounting = await hands.mounting()
    if plan.hangs_mass and mounting is Mounting.HORIZONTAL:
        raise MountingError(
            f"experiment {experiment} hangs a mass on the rod, but the cylinder is mounted horizontally "
            "(fixture MOUNTING 0): gravity does not act along the rod, so the mass would deflect nothing. "
            'Run it on a vertical plant (plant parameter mechanics.mounting = "vertical", rod down)'
        )
    return mounting


class _StateCache:
    def __init__(self) -> None:
        self.payload_kg: float | None = None
        self.clamped: bool | None = None

    def needed(self, step: Fixture) -> Fixture:
        """The part of ``step`` that changes the known state (unknown state always changes)."""
        payload = (
            step.payload_kg if step.payload_kg is not None and step.payload_kg != self.payload_kg else None
        )
        clamped = step.clamped if step.clamped is not None and step.clamped != self.clamped else None
        return Fixture(step.tick, payload, clamped, step.label)

    def forget(self) -> None:
        """After a reset: no payload, rod free."""
        self.payload_kg = 0.0
        self.clamped = False

    def note(self, step: Fixture) -> None:
        if step.payload_kg is not None:
            self.payload_kg = step.payload_kg
        if step.clamped is not None:
            self.clamped = step.clamped


class EmulatorHands:
    """Fixture steps through the emulator's simulation fixture device (payload, clamp)."""

    simulated = True

    def __init__(self, client: BoardClient, board: int) -> None:
        self._client = client
        self._board = board
        self._state = _StateCache()

    async def apply(self, step: Fixture) -> bool:
        todo = self._state.needed(step)
        if todo.clamped is not None:
            await self._client.set_clamped(self._board, todo.clamped)
        if todo.payload_kg is not None:
            await self._client.set_payload_kg(self._board, todo.payload_kg)
        self._state.note(todo)
        return todo.clamped is not None or todo.payload_kg is not None

    async def reset(self) -> bool:
        await self._client.reset_board(self._board)
        self._state.forget()
        return True

    async def mounting(self) -> Mounting | None:
        return await self._client.mounting(self._board)


async def ask_on_terminal(instruction: str) -> None:
    """Print the instruction on stderr and wait for Enter on stdin (in a thread: the loop keeps running)."""
    print(f"\n>>> {instruction}, then press Enter ", end="", file=sys.stderr, flush=True)
    line = await asyncio.to_thread(sys.stdin.readline)
    if not line:
        raise EOFError(f"no operator to confirm: {instruction!r} (stdin is closed)")


class OperatorHands:
    """Fixture steps on real hardware: the operator is asked and the plan waits for the confirmation."""

    simulated = False

    def __init__(self, ask: Ask = ask_on_terminal) -> None:
        self._ask = ask
        self._state = _StateCache()

    async def apply(self, step: Fixture) -> bool:
        todo = self._state.needed(step)
        if todo.payload_kg is None and todo.clamped is None:
            return False
        await self._ask(todo.describe()[0].upper() + todo.describe()[1:])
        self._state.note(todo)
        return True

    async def reset(self) -> bool:
        return False

    async def mounting(self) -> Mounting | None:
        return None
