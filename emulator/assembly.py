"""``build_bridge``: the bus the command line describes - N actuator boards with their plants, the fixture,
and the bridge in front of them, with the Python or the C firmware on the bridge and every board.

The assembly sits above the bus, the firmwares and the plants (it names them all), so that the C firmware's
harness (``emulator/cfirmware/``) can plug into the bus without the bus knowing it."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from typing import Any, Final

from emulator.builds import python_build_id
from emulator.bus.bridge import Bridge
from emulator.bus.fixture import FixtureDevice
from emulator.bus.i2cbus import BoardFirmware, BoardSlot, I2CBus
from emulator.bus.numbering import MAX_BOARD_COUNT, default_addresses, plant_seed
from emulator.commissioning import commissioned_registers
from emulator.cplant import make_plant_impl
from emulator.firmware.board import Board
from emulator.firmware.store import NvMemory
from emulator.nvfile import NvStoreFile
from emulator.plant.base import Plant
from protocol.constants import ACTUATOR_ADDRESS_MAX, ACTUATOR_ADDRESS_MIN
from protocol.nvstore import PERSISTENT_REGISTERS, pack_image
from protocol.registers import by_name

log = logging.getLogger(__name__)

FIRMWARES: Final = ("python", "c", "avr")
"""The firmware the bridge and every board run: the Python one (emulator/firmware, emulator/bus), the C99
one (firmware/, compiled for the host on first use), or the C bridge before the boards' flashable
ATmega328P image run in simavr (firmware/targets/avr, :mod:`emulator.cfirmware.avr`)."""


FIRMWARE_NAMES: Final = {"python": "Python", "c": "C", "avr": "ATmega328P image (in simavr)"}

FORCE_LIMIT_HEADROOM: float = 1.15
"""A user's cylinder: FORCE_LIMIT sits this factor above the largest force its air can make (the blocked
force at full supply, either way), so that only a load or a fault beyond what the cylinder can push trips
it."""

FORCE_LIMIT_OFF: int = 0
"""FORCE_LIMIT's value that switches the force check off."""


def plant_register_defaults(plant_params: Any) -> dict[str, int]:
    """Register defaults (raw) that follow from a given parameter set, for limits the protocol table can only
    give for the default cylinder: FORCE_LIMIT from the blocked forces (FORCE_LIMIT_HEADROOM above the
    larger; off when that is more than the register can hold, since any limit it can hold would trip on the
    cylinder's own force), SOFT_MAX inside the stroke by SOFT_MIN's default margin. Empty for a set that
    states neither (the linear plant)."""
    derived: dict[str, int] = {}
    push = getattr(plant_params, "max_push_force_n", None)
    pull = getattr(plant_params, "max_pull_force_n", None)
    if isinstance(push, float) and isinstance(pull, float):
        limit = by_name("FORCE_LIMIT")
        raw = math.ceil(max(abs(push), abs(pull)) * FORCE_LIMIT_HEADROOM / limit.scale)
        derived[limit.name] = raw if raw <= limit.maximum else FORCE_LIMIT_OFF
    stroke_mm = getattr(getattr(plant_params, "cylinder", None), "stroke_mm", None)
    if isinstance(stroke_mm, float):
        soft_min, soft_max = by_name("SOFT_MIN"), by_name("SOFT_MAX")
        end = min(round(stroke_mm / soft_max.scale), soft_max.maximum)
        derived[soft_max.name] = max(end - soft_min.default, soft_min.default + 1)
    return derived


COMMISSIONED_SAVES: int = 1
"""NV_SAVES of a board as it leaves commissioning: its calibration was saved once."""


def commissioned_image(
    plant_kind: str, plant_params: Any, build_defaults: Mapping[str, int], explicit: Mapping[str, int]
) -> bytes:
    """The store image of a commissioned board: the persistent registers at the table's defaults, the
    plant's limits (``build_defaults``), what a calibration saves for the plant
    (:func:`emulator.commissioning.commissioned_registers`), and last the caller's ``explicit`` values."""
    values = {reg.address: reg.default for reg in PERSISTENT_REGISTERS}
    measured = commissioned_registers(plant_kind, plant_params, build_defaults)
    for name, raw in {**build_defaults, **measured, **explicit}.items():
        reg = by_name(name)
        if reg.persistent:
            values[reg.address] = raw
    return pack_image(values, COMMISSIONED_SAVES)


def board_memory(address: int, image: bytes | None, nv_store: NvStoreFile | None) -> NvMemory:
    """Board ``address``'s memory: from ``nv_store`` when it names the board, else ``image`` (None: blank),
    held by this process alone."""
    if nv_store is not None:
        return nv_store.memory(address, image if image is not None else NvMemory().data)
    return NvMemory(image)


def build_bridge(
    n_boards: int,
    addresses: Sequence[int] | None,
    plant_kind: str,
    seed: int | None,
    plant_params: Any = None,
    *,
    board_registers: Mapping[str, int] | None = None,
    fixture: bool = True,
    ideal_io: bool = False,
    firmware: str = "python",
    commissioned: bool = True,
    nv_store: NvStoreFile | None = None,
    plant_impl: str = "python",
) -> Any:
    """A bridge with ``n_boards`` boards at ``addresses`` (None: 0x10, 0x11, ...), each on a new plant of
    ``plant_kind`` ("nonlinear" or "linear", ``make_plant(plant_kind, plant_params, seed)``), and the
    simulation fixture at 0x7E (``fixture=False``: absent, as on real hardware).

    ``board_registers`` overrides register defaults of every board by name (raw), e.g. {"PWM_DEADZONE": 41};
    given ``plant_params``, the limits that follow from them come first (:func:`plant_register_defaults`);
    ``ideal_io`` is the boards' verification configuration (unquantised sensors and duty, see Board; the
    Python firmware only). Each board gets its own non-volatile memory (:func:`board_memory`): with
    ``commissioned`` (the default) it holds what a calibration would have saved for its plant
    (:mod:`emulator.commissioning`) over those defaults, else it is blank; ``nv_store`` (``--nv-store``)
    keeps the memories in a file instead. ``firmware`` ("python" or "c") is what the bridge and every
    board run; the result is a :class:`emulator.bus.bridge.Bridge` or an
    :class:`emulator.cfirmware.bridge.CBridge`, with the same interface ("avr": the C bridge, and boards
    that are the ATmega328P image, at 0x10..0x1F); ``plant_impl`` ("python" or "c") integrates the physical
    plants (:func:`emulator.cplant.make_plant_impl`). Refuses, naming the problem: an unknown firmware, a
    board count outside 1..16,
    addresses that do not match the count, repeat, or fall outside 0x08..0x77.
    """
    if firmware not in FIRMWARES:
        raise ValueError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
    chosen = _checked_addresses(n_boards, addresses)
    board_type, bridge_type = _firmware_types(firmware)
    plants: dict[int, Plant] = {}
    slots: dict[int, BoardSlot] = {}
    explicit = dict(board_registers or {})
    if plant_params is not None:
        board_registers = {**plant_register_defaults(plant_params), **explicit}
    image = (
        commissioned_image(plant_kind, plant_params, board_registers or {}, explicit)
        if commissioned
        else None
    )
    build = python_build_id()
    for index, address in enumerate(chosen):
        plants[address] = make_plant_impl(plant_kind, plant_params, plant_seed(seed, index), plant_impl)
        memory = board_memory(address, image, nv_store)
        board: BoardFirmware = board_type(
            address, registers=board_registers, ideal_io=ideal_io, memory=memory, build=build
        )
        slots[address] = BoardSlot(board, plants[address])
    boards = {address: slot.firmware for address, slot in slots.items()}
    fixture_device = FixtureDevice(plants, boards=boards, build=build) if fixture else None
    bridge = bridge_type(I2CBus(slots, fixture_device), build=build)
    log.info("bridge and %d board(s) run the %s firmware", n_boards, FIRMWARE_NAMES[firmware])
    log.info("the physical plants are integrated in %s", "C" if plant_impl == "c" else "Python")
    return bridge


def _checked_addresses(n_boards: int, addresses: Sequence[int] | None) -> tuple[int, ...]:
    """The boards' addresses (None: the defaults from 0x10), refused (ValueError, naming the problem) for a
    board count outside 1..16, a count that does not match, a repeat or one outside the actuator range."""
    if not 1 <= n_boards <= MAX_BOARD_COUNT:
        raise ValueError(f"n_boards must be 1..{MAX_BOARD_COUNT}, got {n_boards}")
    chosen = default_addresses(n_boards) if addresses is None else tuple(addresses)
    if len(chosen) != n_boards:
        raise ValueError(f"{n_boards} boards but {len(chosen)} addresses: {[hex(a) for a in chosen]}")
    if len(set(chosen)) != len(chosen):
        raise ValueError(f"addresses repeat: {[hex(a) for a in chosen]}")
    for address in chosen:
        if not ACTUATOR_ADDRESS_MIN <= address <= ACTUATOR_ADDRESS_MAX:
            raise ValueError(
                f"address {address:#04x} outside the actuator range "
                f"{ACTUATOR_ADDRESS_MIN:#04x}..{ACTUATOR_ADDRESS_MAX:#04x}"
            )
    return chosen


def _firmware_types(firmware: str) -> tuple[Any, Any]:
    """(board type, bridge type) of ``firmware``; the C harness is imported only when asked for: the
    Python firmware needs neither it nor a compiler."""
    if firmware == "c":
        from emulator.cfirmware.board import CBoard
        from emulator.cfirmware.bridge import CBridge

        return CBoard, CBridge
    if firmware == "avr":
        from emulator.cfirmware.avr import AvrBoard
        from emulator.cfirmware.bridge import CBridge

        return AvrBoard, CBridge
    return Board, Bridge
