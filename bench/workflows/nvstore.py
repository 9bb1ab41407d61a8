"""Saving a board's configuration in its non-volatile store (NV_COMMAND SAVE, docs/protocol.md).

A board restores its persistent registers (calibration, gain banks, control law, limits) from its store at
every reset and power-up, so what a workflow writes and means to keep (``calibrate``, ``design --apply``)
is saved: :func:`save_configuration` asks for a SAVE and checks that the board took it (NV_SAVES counted
up, NV_STATUS LOADED). A board without a store (no NV_STORE capability) keeps the values until its next
reset, and the caller says so.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.client import BoardClient
from bench.errors import DeviceError
from protocol.constants import Capability, NvCommand, NvStatus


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
    after = await client.read_raw(board, ["NV_SAVES", "NV_STATUS"])
    if after["NV_SAVES"] != (before + 1) & 0xFFFF_FFFF or after["NV_STATUS"] != NvStatus.LOADED:
        raise SaveFailed(
            board,
            f"the store did not take the save: NV_SAVES {before} -> {after['NV_SAVES']}, NV_STATUS "
            f"{after['NV_STATUS']}",
        )
    return SaveResult(stored=True, saves=after["NV_SAVES"])
