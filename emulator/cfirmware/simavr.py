"""An ATmega328P image in simavr, its pins wired to Python: ``firmware/tools/simavr_board.c`` through ctypes.

The harness is a small C library linked against the distribution's libsimavr (built with the host ``cc``,
cached like the firmware): it loads the ELF a lab would flash, models the TWI slave at the register level
(the master is the harness), toggles the encoder pins in quadrature, answers the SPI force ADC and reads
the valves' duty back from Timer0. :class:`Simavr` is that library's interface, in cycles of the 16 MHz
clock; :mod:`emulator.cfirmware.avr` puts a board on the emulated bus with it.
"""

from __future__ import annotations

import ctypes
import enum
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Final

from emulator.cfirmware.build import (
    WARNINGS,
    BuildFailed,
    CompilerMissing,
    cached_build,
    compiler_identity,
    find_compiler,
    firmware_dir,
    generated_files,
    run_compiler,
    write_generated,
)
from protocol.constants import MAX_WIRE_FRAME

HARNESS: Final = "tools/simavr_board.c"
SIMAVR_INCLUDE: Final = Path("/usr/include/simavr")
F_CPU_HZ: Final = 16_000_000
"""The board's clock: cycles per second of device time."""
CYCLES_PER_US: Final = F_CPU_HZ // 1_000_000
ANSWER_BYTES: Final = 1 + MAX_WIRE_FRAME
"""Room for the longest answer the master reads ([length] and a body)."""


class Status(enum.IntEnum):
    """What a bus operation of the harness ended with (``SIM_*`` in the harness)."""

    ACK = 0
    NACK = 1
    TIMEOUT = 2
    STUCK = 3
    """A handler held the clock (or the core ran) far longer than any answer may take."""
    CRASHED = 4
    """The core stopped (sleep with interrupts off, an invalid opcode)."""


class SimavrError(RuntimeError):
    """The simulated MCU stopped or hung: the image is broken, not the bus."""


@lru_cache(maxsize=1)
def harness_library() -> Path:
    """The harness shared library (built on first use, cached per source hash)."""
    cc = find_compiler()
    if not (SIMAVR_INCLUDE / "sim_avr.h").is_file():
        raise CompilerMissing("simavr headers not found: install the Debian package libsimavr-dev")
    source = firmware_dir() / HARNESS
    generated = generated_files()
    key = [
        compiler_identity(cc),
        source.read_bytes(),
        *(text.encode() for _, text in sorted(generated.items())),
    ]

    def produce(directory: Path) -> None:
        gen = write_generated(directory / "generated", generated)
        flags = [*WARNINGS, "-O2", "-fPIC", "-shared", "-isystem", SIMAVR_INCLUDE, f"-I{gen}"]
        run_compiler([cc, *flags, source, "-lsimavr", "-o", directory / "libpn_simavr.so"])

    return cached_build("simavr-board", key, produce, "libpn_simavr.so")


@lru_cache(maxsize=1)
def _library() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(harness_library()))
    p, u8, u16, u32, u64 = ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_uint64
    buf = ctypes.c_char_p
    sig = {
        "pn_sim_open": (p, [buf, u8]),
        "pn_sim_close": (None, [p]),
        "pn_sim_reset": (None, [p]),
        "pn_sim_cycle": (u64, [p]),
        "pn_sim_run": (ctypes.c_int, [p, u64]),
        "pn_sim_run_until_sleep": (ctypes.c_int, [p, u64]),
        "pn_sim_twi_enabled": (u8, [p]),
        "pn_sim_read": (None, [p, u16, buf, u16]),
        "pn_sim_write": (None, [p, u16, buf, u16]),
        "pn_sim_eeprom": (ctypes.c_int, [p, u16, buf, u16]),
        "pn_sim_set_adc": (None, [p, ctypes.c_int16]),
        "pn_sim_encoder_move": (None, [p, ctypes.c_int32, u32]),
        "pn_sim_encoder_left": (ctypes.c_int32, [p]),
        "pn_sim_encoder_script": (ctypes.c_int, [p, ctypes.POINTER(ctypes.c_int8), ctypes.POINTER(u32), u32]),
        "pn_sim_encoder_counts": (ctypes.c_int32, [p]),
        "pn_sim_read_answer": (ctypes.c_int, [p, u8, buf, u8, u32, u32, ctypes.POINTER(u64)]),
        "pn_sim_duty": (ctypes.c_int16, [p]),
        "pn_sim_write_transaction": (ctypes.c_int, [p, u8, buf, u8, u32, u32]),
        "pn_sim_transfer": (ctypes.c_int, [p, u8, buf, u8, buf, u8, u32, u32, ctypes.POINTER(u64)]),
        "pn_sim_handler_cycles": (u64, [p]),
    }
    for name, (restype, argtypes) in sig.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


class Simavr:
    """One ATmega328P running ``elf``, its address jumpers set to ``jumpers`` (bit set: pulled to GND)."""

    def __init__(self, elf: Path, jumpers: int) -> None:
        self._lib = lib = _library()
        handle = lib.pn_sim_open(str(elf).encode(), jumpers)
        if not handle:
            raise BuildFailed(f"simavr could not load {elf}")
        self._sim: int | None = handle
        self._answer = ctypes.create_string_buffer(ANSWER_BYTES)
        self._took = ctypes.c_uint64()

    def close(self) -> None:
        if self._sim is not None:
            self._lib.pn_sim_close(self._sim)
            self._sim = None

    def __del__(self) -> None:
        self.close()

    @property
    def handle(self) -> int:
        if self._sim is None:
            raise SimavrError("the simulated MCU was closed")
        return self._sim

    def _check(self, status: int, what: str) -> Status:
        result = Status(status)
        if result in (Status.STUCK, Status.CRASHED):
            raise SimavrError(f"the ATmega328P {result.name.lower()} during {what} at cycle {self.cycle}")
        return result

    # -- time ---------------------------------------------------------------------------------------------
    @property
    def cycle(self) -> int:
        return int(self._lib.pn_sim_cycle(self.handle))

    def run(self, cycles: int) -> None:
        self._check(self._lib.pn_sim_run(self.handle, max(0, cycles)), "a run")

    def run_until_sleep(self, max_cycles: int) -> None:
        """Until the main loop sleeps with nothing pending."""
        self._check(self._lib.pn_sim_run_until_sleep(self.handle, max_cycles), "a run to idle")

    def reset(self) -> None:
        """A power cycle (the EEPROM keeps its content; the encoder count restarts at zero)."""
        self._lib.pn_sim_reset(self.handle)

    @property
    def on_the_bus(self) -> bool:
        """The TWI is enabled and acknowledges its address (the board has finished starting)."""
        return bool(self._lib.pn_sim_twi_enabled(self.handle))

    # -- memory -------------------------------------------------------------------------------------------
    def read(self, address: int, length: int) -> bytes:
        out = ctypes.create_string_buffer(length)
        self._lib.pn_sim_read(self.handle, address, out, length)
        return out.raw

    def write(self, address: int, data: bytes) -> None:
        self._lib.pn_sim_write(self.handle, address, data, len(data))

    def program_eeprom(self, offset: int, data: bytes) -> None:
        if self._lib.pn_sim_eeprom(self.handle, offset, data, len(data)) < 0:
            raise SimavrError(f"EEPROM write of {len(data)} bytes at {offset} refused")

    # -- pins -----------------------------------------------------------------------------------------------
    def set_force_count(self, count: int) -> None:
        """What the SPI force ADC converts from now on (the 11-bit count of eq (40))."""
        self._lib.pn_sim_set_adc(self.handle, count)

    def move_encoder(self, target_counts: int, edge_cycles: int) -> None:
        """Toggle the encoder pins toward ``target_counts`` (from the board's power-up), an edge every
        ``edge_cycles``."""
        self._lib.pn_sim_encoder_move(self.handle, target_counts, edge_cycles)

    @property
    def encoder_edges_left(self) -> int:
        return int(self._lib.pn_sim_encoder_left(self.handle))

    def script_encoder(self, steps: Sequence[int], gaps: Sequence[int]) -> None:
        """Edges at chosen times from now: edge k moves the count by ``steps[k]`` (+1 or -1) ``gaps[k]``
        cycles after the one before (interrupts at those points of whatever the image does then)."""
        n = len(steps)
        step_array = (ctypes.c_int8 * max(n, 1))(*steps)
        gap_array = (ctypes.c_uint32 * max(n, 1))(*gaps)
        if self._lib.pn_sim_encoder_script(self.handle, step_array, gap_array, n) != 0:
            raise SimavrError("no memory for an encoder script")

    @property
    def duty(self) -> int:
        """The valves' signed duty as the PWM pins drive them (0 while they are not PWM outputs)."""
        return int(self._lib.pn_sim_duty(self.handle))

    # -- the bus ---------------------------------------------------------------------------------------------
    def write_transaction(self, address: int, data: bytes, poll_cycles: int, timeout_cycles: int) -> Status:
        """A write without an answer (a general call, FEED): the address retried while NACKed."""
        status = self._lib.pn_sim_write_transaction(self.handle, address, data, len(data), poll_cycles,
                                                    timeout_cycles)  # fmt: skip
        return self._check(status, "a write")

    def transfer(
        self, address: int, data: bytes, poll_cycles: int, timeout_cycles: int
    ) -> tuple[Status, bytes, int]:
        """A write and its answer: (status, [length][data] or b"" without one, cycles to the answer)."""
        status = self._check(
            self._lib.pn_sim_transfer(
                self.handle,
                address,
                data,
                len(data),
                self._answer,
                ANSWER_BYTES,
                poll_cycles,
                timeout_cycles,
                ctypes.byref(self._took),
            ),
            "a transaction",
        )
        raw = self._answer.raw
        answer = raw[: 1 + raw[0]] if status is Status.ACK else b""
        return status, answer, int(self._took.value)

    def read_answer(self, address: int, poll_cycles: int, timeout_cycles: int) -> tuple[Status, bytes, int]:
        """The answer to the write just made (read again while busy): (status, [length][data] or b"",
        cycles from now to the answer)."""
        status = self._check(
            self._lib.pn_sim_read_answer(
                self.handle,
                address,
                self._answer,
                ANSWER_BYTES,
                poll_cycles,
                timeout_cycles,
                ctypes.byref(self._took),
            ),
            "an answer",
        )
        raw = self._answer.raw
        return status, raw[: 1 + raw[0]] if status is Status.ACK else b"", int(self._took.value)
