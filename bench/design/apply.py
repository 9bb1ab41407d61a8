"""Download a design's gain bank to a board and verify it by reading it back.

Gain-bank registers are written only while the board is idle (the board refuses them otherwise with
WRONG_MODE): the download checks MODE first and refuses to touch a running board. A bank spans more
registers than one atomic write carries, so it goes in consecutive writes; the board being idle, no
controller ever runs on half a bank. CONTROL_LAW (global) is written with it. Then every register is read
back raw and compared with what was sent.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from bench.client import BoardClient
from bench.design.design import Design
from bench.design.registers import design_raw_values
from bench.errors import DeviceError, UsageError
from protocol.constants import MAX_READ_REGISTERS, MAX_WRITE_REGISTERS, Mode

MODE_REGISTER = "MODE"


class BoardNotIdle(UsageError):
    """The board runs a mode other than idle: gains are only written to an idle board."""


class VerifyFailed(DeviceError):
    """The registers read back differ from what was written."""

    def __init__(self, address: int, mismatches: Mapping[str, tuple[int, int]]) -> None:
        detail = ", ".join(f"{name} wrote {w} read {r}" for name, (w, r) in mismatches.items())
        super().__init__(address, -1, "VERIFY_FAILED", None, f"read-back differs: {detail}")
        self.mismatches = dict(mismatches)


@dataclass(frozen=True)
class ApplyResult:
    """What was written to the board (raw values) and that the read-back matched."""

    address: int
    bank: str
    written: dict[str, int]
    verified: bool


def _chunks(values: Mapping[str, int], size: int) -> list[dict[str, int]]:
    items = list(values.items())
    return [dict(items[i : i + size]) for i in range(0, len(items), size)]


async def write_verified(client: BoardClient, address: int, raw: Mapping[str, int]) -> None:
    """Write ``raw`` in chunks of one atomic write each, read every register back, raise on a mismatch."""
    for chunk in _chunks(raw, MAX_WRITE_REGISTERS):
        await client.write_raw(address, chunk)
    read: dict[str, int] = {}
    names = list(raw)
    for i in range(0, len(names), MAX_READ_REGISTERS):
        read.update(await client.read_raw(address, names[i : i + MAX_READ_REGISTERS]))
    mismatches = {name: (raw[name], read.get(name, -1)) for name in raw if read.get(name) != raw[name]}
    if mismatches:
        raise VerifyFailed(address, mismatches)


async def apply_design(client: BoardClient, address: int, design: Design, bank: str) -> ApplyResult:
    """Write ``design`` into ``bank`` of the board at ``address`` (idle only) and verify the read-back.

    Raises ValueError when the design does not fit the bank's registers (nothing is sent),
    :class:`BoardNotIdle` when the board is running, :class:`VerifyFailed` on a read-back mismatch.
    """
    raw = design_raw_values(design, bank)
    mode = (await client.read_raw(address, [MODE_REGISTER]))[MODE_REGISTER]
    if mode != int(Mode.IDLE):
        name = Mode(mode).name if mode in iter(Mode) else str(mode)
        raise BoardNotIdle(
            f"board 0x{address:02X} is in mode {name}: gains are written only while it is idle "
            f"(set it idle first: pneumo-bench set --mode idle)"
        )
    await write_verified(client, address, raw)
    return ApplyResult(address=address, bank=bank, written=raw, verified=True)
