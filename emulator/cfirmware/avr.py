"""The flashable ATmega328P actuator image in the loop: ``AvrBoard``, the board a lab would flash
(``make -C firmware/targets/avr``, ``actuator.elf``) running in simavr behind the Python ``Board`` interface.

It stands where a ``Board`` or a ``CBoard`` stands (a slot on the emulated I2C bus, the fixture's RESET),
and everything crosses the board's pins (:mod:`emulator.cfirmware.simavr`):

- the bridge's transactions are driven onto its TWI byte by byte, at 400 kHz, with the master's polling of
  a busy answer (protocol/i2c.py): :attr:`answer_us` is the time the image took to answer the last one,
  counted in its own cycles at 16 MHz, which the bus compares with the master's timeout;
- the TICK general call is sent when the device clock runs the tick: the plant's force count is what the
  SPI ADC converts, the rod's motion since the last tick has reached the encoder pins as edges spread over
  that tick, and the period's duty is read from the PWM pins and steps the plant;
- power-up (and the fixture's RESET, a power cycle): the image starts with its count at zero; the rod's
  position arrives as encoder edges while it settles, then it joins the bus. Its identity (BOARD_ID and
  CAPABILITIES, SIMULATED included) is the EEPROM's production block, written here as avrdude would; the
  build's register defaults (``registers``, e.g. the limits a plant file implies) are written once it is on
  the bus, with an I2C APPLY, as a lab sets up a board; what the device clock owns (the tick count and the
  lateness registers) runs on across a RESET, as on the other firmwares.

AVR time follows device time: a tick starts at least one period (160,000 cycles) after the previous one;
the transactions between two ticks take the cycles they take. The emulator's view of the board's mode and
faults (for its logs, the linear plant's mode changes) is read from the board's RAM, as a debugger would.
"""

from __future__ import annotations

import re
import struct
import subprocess
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Final

from emulator.cfirmware import images
from emulator.cfirmware.build import build_shared_library
from emulator.cfirmware.simavr import CYCLES_PER_US, F_CPU_HZ, Simavr, SimavrError, Status, harness_library
from emulator.firmware.store import NvMemory
from emulator.plant.base import Plant
from protocol import i2c
from protocol.codec import decode_body, encode_body
from protocol.constants import MAX_SYNC_ENTRIES, TICK_PERIOD_S, DeviceKind
from protocol.firmware import BOARD_CAPABILITIES, BOARD_ID_BASE
from protocol.i2c import Command
from protocol.messages import ReadReply, ReadRequest
from protocol.nvstore import NvImageError, unpack_image
from protocol.registers import by_name, find

ADDRESS_BASE: Final = 0x10
"""Without an identity block the image's address is 0x10 plus its four address jumpers (A0..A3)."""
PERIOD_CYCLES: Final = round(TICK_PERIOD_S * F_CPU_HZ)
BOOT_EDGE_CYCLES: Final = 400
"""Encoder edge spacing while the board settles at power-up (20,000 counts in 0.5 s of its 0.6 s): an edge
is counted right while no other interrupt delays its handler by more than the spacing."""
MIN_EDGE_CYCLES: Final = 400
"""The closest edges of the rod's motion are ever put (a tick with more is extended until they are in)."""
BOOT_LIMIT_CYCLES: Final = 2 * F_CPU_HZ
"""A board not on the bus two seconds after power-up is broken."""
PERIOD_LIMIT_CYCLES: Final = PERIOD_CYCLES
"""A control period that has not finished within one period is broken (its budget is far below)."""
EIMSK: Final = 0x3D
"""The external interrupt mask's data address: the image counts edges once INT0 and INT1 are on."""
ENCODER_INTERRUPTS: Final = 0x03
IDENTITY_BYTES: Final = 10
NV_IMAGE_AT: Final = 0
"""Where the store's image starts in the EEPROM (app/pn_actuator.c)."""
EEPROM_BYTES: Final = 1024
IMAGE_SYMBOL: Final = "pn_avr_actuator"
_U32 = struct.Struct("<I")
_NO_ANSWER: Final = frozenset({Command.FEED})
"""Commands the master writes without reading an answer (and the bus scan's empty probe)."""
_DEVICE_CLOCK_FIELDS: Final = ("tick_count", "reg_tick", "reg_last_lateness", "reg_max_lateness")


def prepare() -> Path:
    """Build everything an ``AvrBoard`` needs (the image, its RAM layout, the simavr harness, the host C
    library of the bridge); the actuator image's ELF."""

    elf = images.build_image("avr", "actuator").elf
    images.layout("avr")
    harness_library()
    build_shared_library()
    return elf


def identity_block(board_id: int, capabilities: int, address: int) -> bytes:
    """The EEPROM production block the image reads its identity and I2C address from
    (targets/avr/actuator_main.c)."""
    head = _U32.pack(board_id) + struct.pack("<HBB", capabilities, address, 0xFF)
    return head + struct.pack("<H", ~sum(head) & 0xFFFF)


@lru_cache(maxsize=4)
def _ram_base(elf: Path) -> int:
    """The data address of the image's actuator object (avr-nm shows data at 0x800000 + address)."""
    nm = images.compiler("avr").replace("gcc", "nm")
    listing = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    match = re.search(rf"^([0-9a-f]+) [bBdD] {IMAGE_SYMBOL}$", listing, re.MULTILINE)
    if match is None:
        raise SimavrError(f"{elf} has no {IMAGE_SYMBOL}")
    return int(match[1], 16) & 0xFFFF


class AvrBoard:
    """The actuator image at I2C ``address`` in simavr (the ``Board`` constructor and interface).

    ``answer_timeout_us`` and ``poll_us`` are the bus master's (protocol/i2c.py); ``registers`` overrides
    register defaults by name (raw values), as on ``Board``; ``memory`` is the board's non-volatile store
    (:class:`emulator.firmware.store.NvMemory`), programmed at the start of the EEPROM as avrdude would,
    which the image loads at every power-up (app/pn_actuator.c); the build's defaults are applied over it
    only where it holds no valid image. Its saves stay in the simulated EEPROM: they are not written back
    to ``memory`` (the harness reads no EEPROM), so ``--nv-store`` keeps what the AVR board started with.
    ``build`` is ignored: the image states its own target (FIRMWARE_BUILD 0: the image states no hash).
    """

    def __init__(
        self,
        address: int,
        *,
        board_id: int | None = None,
        registers: Mapping[str, int] | None = None,
        ideal_io: bool = False,
        answer_timeout_us: int = i2c.ANSWER_TIMEOUT_US,
        poll_us: int = i2c.POLL_US,
        memory: NvMemory | None = None,
        build: int = 0,
    ) -> None:
        if ideal_io:
            raise ValueError("the AVR firmware has no ideal_io verification mode (it always quantises)")
        self.address = address
        self._overrides = _checked_overrides(registers or {})
        build = images.build_image("avr", "actuator")
        self.elf = build.elf
        self._layout = images.layout("avr")
        self._base = _ram_base(build.elf) + self._layout["board"]
        self._sim = Simavr(build.elf, (address - ADDRESS_BASE) & 0x0F)
        identity = BOARD_ID_BASE + address if board_id is None else board_id
        block = identity_block(identity, int(BOARD_CAPABILITIES), address)
        self._sim.program_eeprom(EEPROM_BYTES - IDENTITY_BYTES, block)
        self._stored = False
        """Whether the EEPROM holds a valid image, which the image loads at power-up."""
        if memory is not None:
            self._sim.program_eeprom(NV_IMAGE_AT, bytes(memory.data))
            try:
                unpack_image(bytes(memory.data))
            except NvImageError:
                pass
            else:
                self._stored = True
        self._timeout_cycles = answer_timeout_us * CYCLES_PER_US
        self._poll_cycles = poll_us * CYCLES_PER_US
        self._next_tick = 0
        self._encoder_target = 0
        self._carried: dict[str, bytes] = {}
        self.answer_us = 0
        """How long the image took to answer the last transaction (us, its own cycles at 16 MHz)."""
        self.worst_period_cycles = 0
        """The longest control period so far: from the TICK call's STOP to the main loop's sleep."""

    def close(self) -> None:
        self._sim.close()

    @property
    def answer_timeout_us(self) -> int:
        """How long this board's master polls for an answer (the bus slot sets it to its own)."""
        return self._timeout_cycles // CYCLES_PER_US

    @answer_timeout_us.setter
    def answer_timeout_us(self, value: int) -> None:
        self._timeout_cycles = value * CYCLES_PER_US

    # -- power ----------------------------------------------------------------------------------------------
    def observe(self, plant: Plant) -> None:
        """Power-up: the force ADC shows the plant's force, the rod's position comes in as encoder edges
        while the image settles, then it joins the bus (its live registers read the sensors once)."""
        sim = self._sim
        sim.set_force_count(plant.force_count)
        start = sim.cycle
        while sim.read(EIMSK, 1)[0] & ENCODER_INTERRUPTS != ENCODER_INTERRUPTS:  # counting from here on
            if sim.cycle - start > BOOT_LIMIT_CYCLES:
                raise SimavrError(f"the AVR board {self.address:#04x} never enabled its encoder interrupts")
            sim.run(BOOT_EDGE_CYCLES)
        self._encoder_target = plant.position_counts
        sim.move_encoder(self._encoder_target, BOOT_EDGE_CYCLES)
        while not sim.on_the_bus:
            if sim.cycle - start > BOOT_LIMIT_CYCLES:
                raise SimavrError(f"the AVR board {self.address:#04x} did not join the bus after power-up")
            sim.run(PERIOD_CYCLES // 10)
        if sim.encoder_edges_left:
            raise SimavrError(
                f"{sim.encoder_edges_left} encoder edges of the start position arrived after the board read "
                "its sensors: a start position beyond what the power-up settle counts in"
            )
        sim.run_until_sleep(PERIOD_LIMIT_CYCLES)
        for name, raw in self._carried.items():
            sim.write(self._base + self._layout[name], raw)
        self._carried = {}
        if self._overrides:
            self._apply_defaults()
        self._next_tick = sim.cycle

    def _apply_defaults(self) -> None:
        """The build's defaults, where the image's store did not set the register at power-up (a board
        built with them loads its store over them: Board.reset)."""
        regs = [by_name(name, DeviceKind.ACTUATOR) for name in self._overrides]
        self._apply_pairs(
            [(r.address, self._overrides[r.name]) for r in regs if not (self._stored and r.persistent)]
        )

    def _apply_pairs(self, pairs: list[tuple[int, int]]) -> None:
        for start in range(0, len(pairs), MAX_SYNC_ENTRIES):
            answer = self.i2c_transfer(
                i2c.pack_pairs(Command.APPLY, DeviceKind.ACTUATOR, pairs[start : start + MAX_SYNC_ENTRIES])
            )
            if answer is None or answer[:1] != bytes((i2c.WRITE_RESULT_SIZE,)) or answer[1] != 0:
                raise ValueError(f"registers: the AVR board refused {pairs} ({answer!r})")

    def reset(self) -> None:
        """A power cycle of this board alone (the fixture's RESET): what the device clock owns is carried
        over, everything else starts again from the image's start-up; call :meth:`observe` after it."""
        self._carried = {name: self._read(name, 4) for name in _DEVICE_CLOCK_FIELDS}
        self._sim.reset()

    # -- live state, as a debugger reads it ---------------------------------------------------------------
    def _read(self, field: str, size: int) -> bytes:
        return self._sim.read(self._base + self._layout[field], size)

    @property
    def mode(self) -> int:
        return self._read("mode", 1)[0]

    @property
    def faults(self) -> int:
        return self._read("faults", 1)[0]

    @property
    def status(self) -> int:
        return self._read("status", 1)[0]

    @property
    def pwm_applied(self) -> int:
        return int.from_bytes(self._read("duty", 2), "little", signed=True)

    @property
    def tick_count(self) -> int:
        return int(_U32.unpack(self._read("tick_count", 4))[0])

    @property
    def cycle(self) -> int:
        """The board's clock: cycles since it was created."""
        return self._sim.cycle

    # -- the I2C bus ---------------------------------------------------------------------------------------
    def i2c_transfer(self, tx: bytes) -> bytes | None:
        """One transaction to this board: its answer ([length][data]; the busy answer b"\\x00" when none
        came within the timeout), b"" for a write without one, None when the address was not acknowledged."""
        sim = self._sim
        if not tx or tx[0] in _NO_ANSWER:
            status = sim.write_transaction(self.address, tx, self._poll_cycles, self._timeout_cycles)
            self.answer_us = 0
            sim.run_until_sleep(PERIOD_LIMIT_CYCLES)  # handled before anyone looks at the board again
            return None if status is Status.NACK else b""
        status, answer, took = sim.transfer(self.address, tx, self._poll_cycles, self._timeout_cycles)
        self.answer_us = took // CYCLES_PER_US
        if status is Status.NACK:
            return None
        return answer if status is Status.ACK else i2c.NOT_ANSWERED

    def i2c_general_call(self, data: bytes) -> bool:
        """A general call: TICK is sent when the tick runs (:meth:`tick`), with the sensors where the plant
        is; the others go out now."""
        if data == i2c.TICK_CALL:
            return True
        self._sim.write_transaction(0, data, self._poll_cycles, self._timeout_cycles)
        self._sim.run_until_sleep(PERIOD_LIMIT_CYCLES)
        return False

    def read_raw(self, address: int) -> int:
        """The raw value a host read of ``address`` returns now (signed registers sign-extended), through
        the image's own read path: a ReadRequest FORWARDed to it."""
        answer = self.i2c_transfer(i2c.forward(encode_body(ReadRequest(self.address, 0, (address,)))))
        reply = decode_body(i2c.answer_data(answer)) if answer else None
        if not isinstance(reply, ReadReply):
            raise SimavrError(
                f"the AVR board {self.address:#04x} did not answer a read of {address:#04x}: {reply!r}"
            )
        return int(reply.values[0].value)

    # -- the tick ------------------------------------------------------------------------------------------
    def tick(self, plant: Plant) -> None:
        """One period: at the tick's time the TICK call, the image's period (to its sleep), the duty from
        the PWM pins to the plant, and the plant's motion over the step to the encoder pins."""
        sim = self._sim
        while sim.encoder_edges_left:  # a motion faster than the edges fit in a period
            sim.run(MIN_EDGE_CYCLES * sim.encoder_edges_left)
        sim.set_force_count(plant.force_count)
        if self._next_tick > sim.cycle:
            sim.run(self._next_tick - sim.cycle)
        start = sim.cycle
        sim.write_transaction(0, i2c.TICK_CALL, self._poll_cycles, self._timeout_cycles)
        sim.run_until_sleep(PERIOD_LIMIT_CYCLES)
        self.worst_period_cycles = max(self.worst_period_cycles, sim.cycle - start)
        plant.step(sim.duty)
        self._next_tick = start + PERIOD_CYCLES
        target = plant.position_counts
        edges = abs(target - self._encoder_target)
        self._encoder_target = target
        room = max(self._next_tick - sim.cycle, 0)
        sim.move_encoder(target, max(MIN_EDGE_CYCLES, room // (edges + 1)))


def _checked_overrides(registers: Mapping[str, int]) -> dict[str, int]:
    checked = {}
    for name, raw in registers.items():
        reg = by_name(name, DeviceKind.ACTUATOR)
        if find(DeviceKind.ACTUATOR, reg.address) is None or not reg.minimum <= raw <= reg.maximum:
            raise ValueError(f"{name}: raw value {raw} outside [{reg.minimum}, {reg.maximum}]")
        checked[name] = raw
    return checked
