"""Saving a board's configuration in its non-volatile store (NV_COMMAND SAVE, docs/protocol.md).

A board restores its persistent registers (calibration, gain banks, control law, limits) from its store at
every reset and power-up, so what a workflow writes and means to keep (``calibrate``, ``design --apply``)
is saved: :func:`save_configuration` asks for a SAVE and checks that the board took it (NV_SAVES counted
up, NV_STATUS LOADED). A board whose memory is slow to write (an EEPROM: 3.4 ms per byte, written one per
pass of its main loop) finishes the save after its reply: the check waits for it, up to
:data:`SAVE_WAIT_S` of device time. A board without a store (no NV_STORE capability) keeps the values until
its next reset, and the caller says so.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from bench.client import BoardClient
from bench.errors import DeviceError
from protocol.constants import Capability, NvCommand, NvStatus, TimeMode

SAVE_WAIT_S: float = 3.0
"""Device time a save may take after the board's reply (a whole image into an EEPROM: 197 x 3.4 ms, one
byte per 10 ms tick at worst, is 2 s)."""


@dataclass(frozen=True)
class SaveResult:
    """What a save did: whether the board has a store, and its NV_SAVES after the save."""

    stored: bool
    saves: int | None = None


class SaveFailed(DeviceError):
    """The board took the SAVE but its store does not show it."""

    def __init__(self, address: int, detail: str) -> None:
        super().__init__(address, -1, "SAVE_FAILED", None, detail)


async def save_configuration(client: BoardClient, board: int) -> SaveResult:
    """SAVE the board's persistent registers (the board must be idle); SaveFailed when NV_SAVES did not
    count up or NV_STATUS is not LOADED afterwards. A board without the NV_STORE capability is left alone:
    ``SaveResult(stored=False)``."""
    identity = await client.identify(board)
    if not identity.capabilities & Capability.NV_STORE:
        return SaveResult(stored=False)
    before = (await client.read_raw(board, ["NV_SAVES"]))["NV_SAVES"]
    await client.write_raw(board, {"NV_COMMAND": int(NvCommand.SAVE)})
    wanted = (before + 1) & 0xFFFF_FFFF
    after = await client.read_raw(board, ["NV_SAVES", "NV_STATUS"])
    for _ in range(round(SAVE_WAIT_S / client.tick_s)):
        if after["NV_SAVES"] == wanted:
            break
        if client.time_mode is TimeMode.LOCKSTEP:  # the device runs only on credit
            await client.run_until_tick(await client.device_tick() + 1)
        else:
            await asyncio.sleep(client.tick_s)
        after = await client.read_raw(board, ["NV_SAVES", "NV_STATUS"])
    if after["NV_SAVES"] != wanted or after["NV_STATUS"] != NvStatus.LOADED:
        raise SaveFailed(
            board,
            f"the store did not take the save: NV_SAVES {before} -> {after['NV_SAVES']}, NV_STATUS "
            f"{after['NV_STATUS']}",
        )
    return SaveResult(stored=True, saves=after["NV_SAVES"])
