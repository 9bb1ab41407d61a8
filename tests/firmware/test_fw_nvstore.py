"""The non-volatile store in both firmwares: SAVE keeps the persistent registers, every reset restores them
and clears the rest, the two firmwares write the same image bytes and load each other's, and an image
that is damaged or of another layout is refused whole."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from emulator.cfirmware.board import CBoard
from emulator.firmware.board import Board
from emulator.firmware.store import NvMemory
from protocol.constants import ErrorCode, FaultBit, Mode, NvCommand, NvStatus
from protocol.nvstore import NV_IMAGE_SIZE, PERSISTENT_REGISTERS, unpack_image
from protocol.registers import by_name

ADDRESS = 0x10
BUILD_DEFAULTS = {"PWM_DEADZONE": 7, "FORCE_LIMIT": 13_000}
"""A build's own defaults (the emulator gives every board the limits of its plant this way)."""
FIRMWARES: dict[str, Callable[..., Board | CBoard]] = {"python": Board, "c": CBoard}
CONFIGURATION = {"PWM_DEADZONE": 41, "POSITION_KNEE_COMMAND": 180, "POSITION_KNEE_PWM": 48,
                 "POSITION_PC": 38_434_000, "FORCE_PWM_DITHER": 1, "SOFT_MIN": 500}  # fmt: skip
VOLATILE = {"POSITION_SETPOINT": 12_345, "PWM_OPEN_LOOP": -20, "PRBS_AMPLITUDE": 33}


def a(name: str) -> int:
    return by_name(name).address


def raw(board: Board | CBoard, name: str) -> int:
    return board.read_raw(a(name))


def write(board: Board | CBoard, values: dict[str, int]) -> ErrorCode | None:
    issue = board.write([(a(n), v) for n, v in values.items()])
    return None if issue is None else issue[0]


def make(firmware: str, memory: NvMemory | None = None) -> Board | CBoard:
    return FIRMWARES[firmware](ADDRESS, registers=BUILD_DEFAULTS, memory=memory)


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_a_save_survives_reset_and_power_up_and_the_volatile_state_is_cleared(firmware: str) -> None:
    memory = NvMemory()
    board = make(firmware, memory)
    assert raw(board, "NV_STATUS") == NvStatus.BLANK and raw(board, "NV_SAVES") == 0
    # values and the save in one write: the save acts after the write's own values
    assert write(board, {**CONFIGURATION, "NV_COMMAND": int(NvCommand.SAVE)}) is None
    assert raw(board, "NV_SAVES") == 1 and raw(board, "NV_STATUS") == NvStatus.LOADED
    assert write(board, {**VOLATILE, "PWM_DEADZONE": 3, "MODE": int(Mode.OPEN_LOOP)}) is None
    board.tick(_Rest())
    board.reset()
    for name, value in CONFIGURATION.items():
        assert raw(board, name) == value, name
    for name in VOLATILE:
        assert raw(board, name) == by_name(name).default, name
    assert board.mode == Mode.IDLE and raw(board, "NV_STATUS") == NvStatus.LOADED
    # a power cycle: a new board on the same memory
    again = make(firmware, memory)
    assert {n: raw(again, n) for n in CONFIGURATION} == CONFIGURATION
    assert raw(again, "FORCE_LIMIT") == BUILD_DEFAULTS["FORCE_LIMIT"]  # saved with the rest


def test_both_firmwares_write_the_same_image_and_load_each_others() -> None:
    images = {}
    for firmware in FIRMWARES:
        memory = NvMemory()
        board = make(firmware, memory)
        assert write(board, {**CONFIGURATION, "NV_COMMAND": int(NvCommand.SAVE)}) is None
        images[firmware] = bytes(memory.data)
    assert len(images["python"]) == NV_IMAGE_SIZE and images["python"] == images["c"]
    decoded = unpack_image(images["c"])
    assert decoded.saves == 1 and decoded.values[a("POSITION_PC")] == CONFIGURATION["POSITION_PC"]
    for source, target in (("python", "c"), ("c", "python")):
        board = make(target, NvMemory(images[source]))
        assert {n: raw(board, n) for n in CONFIGURATION} == CONFIGURATION, f"{source} -> {target}"
        every = [r.address for r in PERSISTENT_REGISTERS]
        assert [board.read_raw(r) for r in every] == [make(source, NvMemory(images[source])).read_raw(r)
                                                    for r in every]  # fmt: skip


@pytest.mark.parametrize("firmware", FIRMWARES)
@pytest.mark.parametrize("damage", ["crc", "layout", "range"])
def test_a_damaged_image_is_refused_whole(firmware: str, damage: str) -> None:
    memory = NvMemory()
    assert write(make("python", memory), {**CONFIGURATION, "NV_COMMAND": int(NvCommand.SAVE)}) is None
    image = bytearray(memory.data)
    if damage == "crc":
        image[20] ^= 0x01
    elif damage == "layout":
        image[2] ^= 0xFF
    else:  # PWM_DEADZONE (u8, 0..254) set to 255, the CRC made to match
        from protocol.crc import crc16
        from protocol.nvstore import NV_HEADER_SIZE

        at = NV_HEADER_SIZE + sum(
            {"u8": 1, "i8": 1, "u16": 2, "i16": 2}.get(r.type.value, 4)
            for r in PERSISTENT_REGISTERS
            if r.address < a("PWM_DEADZONE")
        )
        image[at] = 255
        image[-2:] = crc16(bytes(image[:-2])).to_bytes(2, "little")
    board = make(firmware, NvMemory(bytes(image)))
    assert raw(board, "NV_STATUS") == NvStatus.REFUSED
    assert raw(board, "PWM_DEADZONE") == BUILD_DEFAULTS["PWM_DEADZONE"]  # nothing of it loaded
    assert raw(board, "POSITION_PC") == by_name("POSITION_PC").default


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_erase_leaves_the_build_defaults_from_the_next_reset_and_restore_reloads(firmware: str) -> None:
    memory = NvMemory()
    board = make(firmware, memory)
    assert write(board, {**CONFIGURATION, "NV_COMMAND": int(NvCommand.SAVE)}) is None
    assert write(board, {"PWM_DEADZONE": 45}) is None
    assert write(board, {"NV_COMMAND": int(NvCommand.RESTORE)}) is None
    assert raw(board, "PWM_DEADZONE") == CONFIGURATION["PWM_DEADZONE"]
    assert write(board, {"NV_COMMAND": int(NvCommand.ERASE)}) is None
    assert bytes(memory.data) == b"\xff" * NV_IMAGE_SIZE
    assert raw(board, "PWM_DEADZONE") == CONFIGURATION["PWM_DEADZONE"]  # kept until the reset
    board.reset()
    assert raw(board, "PWM_DEADZONE") == BUILD_DEFAULTS["PWM_DEADZONE"]
    assert raw(board, "NV_STATUS") == NvStatus.BLANK and raw(board, "NV_SAVES") == 0


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_the_store_is_written_only_while_idle_and_the_callback_sees_every_save(firmware: str) -> None:
    seen: list[bytes] = []
    board = make(firmware, NvMemory(written=seen.append))
    board.observe(_Rest())
    assert write(board, {"PWM_OPEN_LOOP": 10, "MODE": int(Mode.OPEN_LOOP)}) is None
    board.tick(_Rest())
    assert write(board, {"NV_COMMAND": int(NvCommand.SAVE)}) == ErrorCode.WRONG_MODE
    assert not seen and raw(board, "NV_SAVES") == 0
    assert write(board, {"MODE": int(Mode.IDLE)}) is None
    for _ in range(2):
        assert write(board, {"NV_COMMAND": int(NvCommand.SAVE)}) is None
    assert len(seen) == 2 and unpack_image(seen[-1]).saves == 2
    assert not board.faults & FaultBit.SOFT_LIMIT


class _Rest:
    """A plant at rest mid-stroke (sensors only)."""

    position_counts = 10_000
    force_count = 124

    def step(self, duty: float) -> None:
        pass
