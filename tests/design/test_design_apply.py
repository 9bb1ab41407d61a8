"""Download logic against an in-memory board: idle check, chunked atomic writes, read-back verification."""

from __future__ import annotations

import pytest
from paper_design_data import POSITION_POLES, POSITION_PSI, TS_S

from bench.design.design import design_pfc_o
from bench.workflows.design import BoardNotIdle, VerifyFailed, apply_design
from protocol.constants import MAX_WRITE_REGISTERS, ControlLaw, Mode


class MemoryBoard:
    """Holds raw register values; ``corrupt`` names a register whose stored value is off by one."""

    def __init__(self, mode: int = int(Mode.IDLE), corrupt: str | None = None) -> None:
        self.regs: dict[str, int] = {"MODE": mode}
        self.writes: list[dict[str, int]] = []
        self.corrupt = corrupt

    async def read_raw(self, address: int, names):
        return {name: self.regs[name] for name in names}

    async def write_raw(self, address: int, values):
        assert len(values) <= MAX_WRITE_REGISTERS
        self.writes.append(dict(values))
        for name, value in values.items():
            self.regs[name] = value + (1 if name == self.corrupt else 0)
        return 0


@pytest.fixture
def design(position_model):
    return design_pfc_o(
        position_model,
        ts_s=TS_S,
        psi=POSITION_PSI,
        n=2,
        observer_poles=POSITION_POLES,
        law=ControlLaw.PAPER,
        reference_step=10.0,
        pwm_limit=255,
        max_first_move_factor=4,
    )


async def test_apply_writes_the_bank_and_the_law_in_chunks(design) -> None:
    board = MemoryBoard()
    result = await apply_design(board, 0x10, design, "position")
    assert result.verified and len(board.writes) == 2
    assert board.regs["CONTROL_LAW"] == 0 and board.regs["POSITION_N"] == 2
    assert {k: board.regs[k] for k in result.written} == result.written


async def test_running_board_is_refused_and_untouched(design) -> None:
    board = MemoryBoard(mode=int(Mode.POSITION))
    with pytest.raises(BoardNotIdle, match="mode POSITION: gains are written only while it is idle"):
        await apply_design(board, 0x10, design, "position")
    assert board.writes == []


async def test_read_back_mismatch_is_reported(design) -> None:
    board = MemoryBoard(corrupt="POSITION_KC2")
    with pytest.raises(VerifyFailed, match="POSITION_KC2 wrote -808227 read -808226"):
        await apply_design(board, 0x10, design, "position")
