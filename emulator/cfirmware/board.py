"""The C actuator board (``firmware/src/pn_board.c``) behind the Python firmware's ``Board`` interface.

A ``CBoard`` can stand wherever an ``emulator.firmware.board.Board`` stands (a slot on the emulated I2C
bus, the oracles): the bus hands it the bytes of I2C transactions (``i2c_transfer``, ``i2c_general_call``:
``firmware/src/pn_board_i2c.c``), the TICK general call runs ``tick(plant)``, which passes the plant's
encoder and ADC counts to ``fw_tick`` and steps the plant with the duty it returns. ``handle``,
``check_write`` and ``write`` are the same operations for tests, through the same C code.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Final

from emulator.cfirmware.build import build_id
from emulator.cfirmware.codec import RegVal, Sample, library
from emulator.firmware.store import NvMemory
from emulator.plant.base import Plant
from protocol import i2c
from protocol.codec import decode_body, encode_body
from protocol.constants import MAX_WIRE_FRAME, DeviceKind, ErrorCode, FirmwareTarget
from protocol.firmware import BOARD_CAPABILITIES, BOARD_ID_BASE, FIRMWARE_VERSION
from protocol.i2c import Command
from protocol.messages import BoardSample, ErrorReply, IdentifyReply, Message, ReadReply, WriteReply
from protocol.registers import by_name, find

_ANSWER: Final = 1 + MAX_WIRE_FRAME
"""PN_I2C_ANSWER_BUFFER: the C builds a reply as a wire frame before it unframes it."""
_WRITES: Final = frozenset({int(Command.FORWARD), int(Command.APPLY)})
"""The transactions that may carry an NV_COMMAND."""


class Identity(ctypes.Structure):
    _fields_ = [("board_id", ctypes.c_uint32), ("capabilities", ctypes.c_uint16),
                ("firmware_major", ctypes.c_uint8), ("firmware_minor", ctypes.c_uint8),
                ("firmware_patch", ctypes.c_uint8), ("target", ctypes.c_uint8),
                ("build", ctypes.c_uint32)]  # fmt: skip


def _declare(lib: ctypes.CDLL) -> None:
    p = ctypes.c_void_p
    u8, i16, i32, u32 = ctypes.c_uint8, ctypes.c_int16, ctypes.c_int32, ctypes.c_uint32
    sig = {
        "pn_host_board_size": (ctypes.c_size_t, []),
        "pn_host_board_tick_count": (u32, [p]),
        "pn_host_board_compliance_r7": (ctypes.c_int64, [p]),
        "pn_board_i2c_transfer": (u8, [p, ctypes.c_char_p, u8, ctypes.c_char_p]),
        "pn_board_i2c_general_call": (u8, [p, ctypes.c_char_p, u8]),
        "pn_board_init": (None, [p, u8, ctypes.POINTER(Identity)]),
        "pn_board_reset": (None, [p, ctypes.POINTER(Identity)]),
        "pn_board_set_default": (u8, [p, u8, u32]),
        "pn_board_check_write": (u8, [p, ctypes.POINTER(RegVal), u8, ctypes.POINTER(u8)]),
        "pn_board_write": (u8, [p, ctypes.POINTER(RegVal), u8, ctypes.POINTER(u8)]),
        "pn_board_read": (u32, [p, u8]),
        "pn_board_feed_watchdog": (None, [p]),
        "pn_board_set_lateness": (None, [p, u32, u32, u8]),
        "pn_board_safe_shutdown": (None, [p]),
        "pn_board_observe": (None, [p, i32, i16]),
        "fw_tick": (i16, [p, i32, i16]),
        "pn_board_sample": (None, [p, ctypes.POINTER(Sample)]),
        "pn_board_nv_request": (u8, [p]),
        "pn_host_nv_size": (ctypes.c_uint16, []),
        "pn_host_nv_load": (None, [p, p]),
        "pn_host_nv_service": (u8, [p, p]),
    }
    for name, (restype, argtypes) in sig.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes


_declared: set[int] = set()


def board_library() -> ctypes.CDLL:
    """The host library with the board functions declared."""
    lib = library()
    if id(lib) not in _declared:
        _declare(lib)
        _declared.add(id(lib))
    return lib


class CBoard:
    """One C actuator board at I2C ``address`` (the Python ``Board``'s constructor and interface).

    ``registers`` overrides register defaults by name (raw values, range-checked), as on ``Board``;
    ``memory`` is its non-volatile memory (:class:`emulator.firmware.store.NvMemory`, default blank): the C
    core writes and reads the same image bytes as the Python firmware, through a host buffer
    (``firmware/targets/host/pn_nv_host.c``), and every SAVE or ERASE is written back to ``memory``.
    ``build`` is ignored: the C board reports its own build (:func:`emulator.cfirmware.build.build_id`).
    """

    def __init__(
        self,
        address: int,
        *,
        board_id: int | None = None,
        registers: Mapping[str, int] | None = None,
        ideal_io: bool = False,
        memory: NvMemory | None = None,
        build: int = 0,
    ) -> None:
        if ideal_io:
            raise ValueError("the C firmware has no ideal_io verification mode (it always quantises)")
        self._lib = lib = board_library()
        words = (lib.pn_host_board_size() + 7) // 8
        self._state = (ctypes.c_uint64 * words)()
        self.memory = memory if memory is not None else NvMemory()
        self._nv = (ctypes.c_uint8 * lib.pn_host_nv_size()).from_buffer_copy(bytes(self.memory.data))
        major, minor, patch = FIRMWARE_VERSION
        identity = Identity(BOARD_ID_BASE + address if board_id is None else board_id,
                            int(BOARD_CAPABILITIES), major, minor, patch, int(FirmwareTarget.C_HOST),
                            build_id(Path(lib._name)))  # fmt: skip
        lib.pn_board_init(self._state, address, ctypes.byref(identity))
        self._identity = identity
        self._overrides = dict(registers or {})
        self._set_defaults()
        lib.pn_host_nv_load(self._state, self._nv)
        period = self.read_raw(by_name("SQUARE_PERIOD").address)
        high = self.read_raw(by_name("SQUARE_HIGH_TICKS").address)
        if not (period >= 2 and 0 <= high < period):
            raise ValueError(
                f"registers: SQUARE_HIGH_TICKS {high} must be < SQUARE_PERIOD {period} (0 = half)"
            )
        self.address = address
        self._sample = Sample()
        # bound once: the tick path makes two foreign calls per board and tick, nothing else
        self._fw_tick = lib.fw_tick
        self._sample_into = lib.pn_board_sample
        self._sample_ref = ctypes.byref(self._sample)
        self._transfer = lib.pn_board_i2c_transfer
        self._general_call = lib.pn_board_i2c_general_call
        self._answer = ctypes.create_string_buffer(_ANSWER)

    def _set_defaults(self) -> None:
        for name, raw in self._overrides.items():
            reg = by_name(name, DeviceKind.ACTUATOR)
            if not self._lib.pn_board_set_default(self._state, reg.address, raw & 0xFFFF_FFFF):
                raise ValueError(f"{name}: raw value {raw} outside [{reg.minimum}, {reg.maximum}]")

    def reset(self) -> None:
        """Return to the power-up state (this board's overrides included), keeping what the device clock
        owns, as ``Board.reset`` does; call :meth:`observe` after it. Backs the fixture's RESET."""
        self._lib.pn_board_reset(self._state, ctypes.byref(self._identity))
        self._set_defaults()
        self._lib.pn_host_nv_load(self._state, self._nv)

    def _serve_store(self) -> None:
        """Carry out an NV_COMMAND the last write left (as a target's main loop does after a frame)."""
        if self._lib.pn_board_nv_request(self._state) and self._lib.pn_host_nv_service(self._state, self._nv):
            self.memory.write(bytes(self._nv))

    # -- live state the bus reads --------------------------------------------------------------------------
    def _live(self) -> Sample:
        self._sample_into(self._state, self._sample_ref)
        return self._sample

    @property
    def mode(self) -> int:
        return int(self._live().mode)

    @property
    def faults(self) -> int:
        return int(self._live().faults)

    @property
    def status(self) -> int:
        return int(self._live().status)

    @property
    def pwm_applied(self) -> int:
        return int(self._live().pwm)

    @property
    def tick_count(self) -> int:
        return int(self._lib.pn_host_board_tick_count(self._state))

    # -- the I2C bus --------------------------------------------------------------------------------------
    def i2c_transfer(self, tx: bytes) -> bytes:
        """Answer one I2C transaction the bridge addressed to this board (``pn_board_i2c_transfer``)."""
        n = self._transfer(self._state, tx, len(tx), self._answer)
        if tx and tx[0] in _WRITES:
            self._serve_store()
        return self._answer.raw[:n]

    def i2c_general_call(self, data: bytes) -> bool:
        """Take one general call; True when a control period is due now."""
        return bool(self._general_call(self._state, data, len(data)))

    # -- host requests -------------------------------------------------------------------------------------
    def handle(self, request: Message) -> IdentifyReply | ReadReply | WriteReply | ErrorReply:
        """Answer one host request addressed to this board, FORWARDed through the C I2C slave."""
        data = i2c.answer_data(self.i2c_transfer(i2c.forward(encode_body(request))))
        reply = decode_body(data) if data else None
        if not isinstance(reply, IdentifyReply | ReadReply | WriteReply | ErrorReply):
            return ErrorReply(self.address, getattr(request, "seq", 0), ErrorCode.UNKNOWN_MESSAGE)
        return reply

    def _pairs(self, pairs: Sequence[tuple[int, int]]) -> ctypes.Array[RegVal]:
        return (RegVal * max(1, len(pairs)))(*(RegVal(reg, raw & 0xFFFF_FFFF) for reg, raw in pairs))

    def check_write(self, pairs: Sequence[tuple[int, int]]) -> tuple[ErrorCode, int] | None:
        """Why the write would be refused (code, register), or None; changes nothing."""
        reg = ctypes.c_uint8()
        code = self._lib.pn_board_check_write(self._state, self._pairs(pairs), len(pairs), ctypes.byref(reg))
        return None if code == 0 else (ErrorCode(code), int(reg.value))

    def write(self, pairs: Sequence[tuple[int, int]]) -> tuple[ErrorCode, int] | None:
        """Apply a host write atomically: all pairs, or (returning the refusal) none."""
        reg = ctypes.c_uint8()
        code = self._lib.pn_board_write(self._state, self._pairs(pairs), len(pairs), ctypes.byref(reg))
        self._serve_store()
        return None if code == 0 else (ErrorCode(code), int(reg.value))

    def read_raw(self, address: int) -> int:
        """The raw value a host read of ``address`` returns now (signed registers sign-extended)."""
        raw = int(self._lib.pn_board_read(self._state, address))
        reg = find(DeviceKind.ACTUATOR, address)
        if reg is not None and reg.wire_signed and raw & 0x8000_0000:
            return raw - (1 << 32)
        return raw

    def feed_watchdog(self) -> None:
        self._lib.pn_board_feed_watchdog(self._state)

    def set_tick_lateness(self, last_us: int, max_us: int, overrun: bool) -> None:
        clamp = lambda v: min(max(v, 0), 0xFFFF_FFFF)  # noqa: E731
        self._lib.pn_board_set_lateness(self._state, clamp(last_us), clamp(max_us), bool(overrun))

    def safe_shutdown(self) -> None:
        self._lib.pn_board_safe_shutdown(self._state)

    # -- the tick ------------------------------------------------------------------------------------------
    def observe(self, plant: Plant) -> None:
        self._lib.pn_board_observe(self._state, plant.position_counts, plant.force_count)

    def tick(self, plant: Plant) -> None:
        """One sample Ts: ``fw_tick`` on the plant's sensor counts, then the plant stepped with the duty."""
        plant.step(self._fw_tick(self._state, plant.position_counts, plant.force_count))

    def sample(self) -> BoardSample:
        """This board's telemetry sample of the last tick (the C struct's fields are in range by type)."""
        s = self._live()
        return BoardSample._from_wire(
            (s.board, s.position, s.force, s.pwm, s.setpoint, s.mode, s.status, s.faults)
        )
