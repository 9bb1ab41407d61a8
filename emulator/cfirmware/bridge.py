"""The C bridge (``firmware/app/pn_bridge.c``) behind the Python bridge's interface, on the emulated I2C bus.

A ``CBridge`` stands wherever an :class:`emulator.bus.bridge.Bridge` stands (the app, the device clock, the
tests): the same methods and properties. The C code runs on the host HAL
(``firmware/targets/host/pn_hal_host.c``) connected to two Python functions: its I2C transactions go to the
:class:`emulator.bus.i2cbus.I2CBus` (so the boards behind it may run either firmware), its UART frames into
the list :meth:`take_outgoing` hands out. An exception raised inside one of those callbacks cannot cross the
C code; it is kept and raised again when the C call returns, so a failing device fails the emulator as it
would with the Python bridge.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path
from typing import Final

from emulator.bus.i2cbus import BusView, I2CBus
from emulator.cfirmware.board import Identity, board_library
from emulator.cfirmware.build import build_id
from protocol.constants import BRIDGE_ADDRESS, GENERAL_CALL_ADDRESS, DeviceKind, FirmwareTarget, TimeMode
from protocol.firmware import BOARD_ID_BASE, BRIDGE_CAPABILITIES, FIRMWARE_VERSION
from protocol.registers import by_name

_KIND = DeviceKind.BRIDGE
_ACK: Final = 0
_NACK: Final = 1
_U32_MAX: Final = 0xFFFF_FFFF
_SPEED = by_name("SPEED_X100", _KIND)

_I2C_FN = ctypes.CFUNCTYPE(
    ctypes.c_uint8,
    ctypes.c_uint8,
    ctypes.POINTER(ctypes.c_uint8),
    ctypes.c_uint8,
    ctypes.c_void_p,
    ctypes.c_uint8,
)
_UART_FN = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_uint8), ctypes.c_uint8)

_declared: set[int] = set()


def _bridge_library() -> ctypes.CDLL:
    lib = board_library()
    if id(lib) in _declared:
        return lib
    p, u8, u16, u32 = ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32
    sig = {
        "pn_host_bridge_size": (ctypes.c_size_t, []),
        "pn_host_bridge_tick_count": (u32, [p]),
        "pn_host_bridge_queue_len": (u8, [p]),
        "pn_host_hal_size": (ctypes.c_size_t, []),
        "pn_host_hal_connect": (None, [p, _I2C_FN, _UART_FN]),
        "pn_bridge_init": (None, [p, p, ctypes.POINTER(Identity)]),
        "pn_bridge_receive": (None, [p, p, ctypes.c_char_p, u16]),
        "pn_bridge_tick": (None, [p, p]),
        "pn_bridge_set_lateness": (None, [p, p, u32, u32]),
        "pn_bridge_safe_shutdown": (None, [p, p]),
        "pn_bridge_take_credit": (u8, [p]),
        "pn_bridge_read": (u32, [p, u8]),
        "pn_bridge_set": (u8, [p, u8, u32]),
        "pn_bridge_note_dropped": (None, [p, u32]),
    }
    for name, (restype, argtypes) in sig.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    _declared.add(id(lib))
    return lib


def _clamp_u32(value: int) -> int:
    return 0 if value < 0 else _U32_MAX if value > _U32_MAX else value


class CBridge(BusView):
    """The C bridge in front of the devices on ``bus`` (the constructor and interface of ``Bridge``)."""

    def __init__(
        self,
        bus: I2CBus,
        *,
        baud: int | None = None,
        time_mode: int = TimeMode.REALTIME,
        speed_factor: float = 1.0,
        build: int = 0,
    ) -> None:
        """``build`` is ignored: the C bridge reports its own build."""
        self.bus = bus
        self._lib = lib = _bridge_library()
        self._state = (ctypes.c_uint64 * ((lib.pn_host_bridge_size() + 7) // 8))()
        self._hal = (ctypes.c_uint64 * ((lib.pn_host_hal_size() + 7) // 8))()
        self._outgoing: list[bytes] = []
        self._failure: BaseException | None = None
        # kept on the instance: the C code holds the two pointers for the bridge's whole life
        self._i2c_callback = _I2C_FN(self._on_i2c)
        self._uart_callback = _UART_FN(self._on_uart)
        lib.pn_host_hal_connect(self._hal, self._i2c_callback, self._uart_callback)
        major, minor, patch = FIRMWARE_VERSION
        identity = Identity(BOARD_ID_BASE + BRIDGE_ADDRESS, int(BRIDGE_CAPABILITIES), major, minor, patch,
                            int(FirmwareTarget.C_HOST), build_id(Path(lib._name)))  # fmt: skip
        self._call(lib.pn_bridge_init, ctypes.byref(identity))
        self._receive = lib.pn_bridge_receive
        self._tick = lib.pn_bridge_tick
        self.frames_out = 0
        if baud is not None:
            self.set_baud(baud)
        self.set_time_mode(time_mode, speed_factor)

    # -- the HAL's two ends ----------------------------------------------------------------------------
    def _on_i2c(self, address: int, tx: ctypes._Pointer, tx_len: int, rx: int | None, rx_len: int) -> int:
        try:
            data = ctypes.string_at(tx, tx_len) if tx_len else b""
            if address == GENERAL_CALL_ADDRESS:
                self.bus.general_call(data)
                return _ACK
            answer = self.bus.transfer(address, data)
            if answer is None:
                return _NACK
            n = min(len(answer), rx_len)
            if n and rx is not None:
                ctypes.memmove(rx, answer, n)
            return _ACK
        except BaseException as error:  # cannot cross the C frames: raised again by _call
            self._failure = self._failure or error
            return _NACK

    def _on_uart(self, data: ctypes._Pointer, length: int) -> None:
        self._outgoing.append(ctypes.string_at(data, length))

    def _call(self, function: ctypes._CFuncPtr, *args: object) -> None:
        function(self._state, self._hal, *args)
        if self._failure is not None:
            failure, self._failure = self._failure, None
            raise failure

    # -- device time ------------------------------------------------------------------------------------
    @property
    def tick_count(self) -> int:
        """Ticks run so far (the TICK register; the C counter is 32 bits and wraps after 497 days)."""
        return int(self._lib.pn_host_bridge_tick_count(self._state))

    def _register(self, name: str) -> int:
        return int(self._lib.pn_bridge_read(self._state, by_name(name, _KIND).address))

    @property
    def time_mode(self) -> int:
        return self._register("TIME_MODE")

    @property
    def speed_factor(self) -> float:
        if self.time_mode == TimeMode.REALTIME:
            return 1.0
        return self._register("SPEED_X100") * _SPEED.scale

    def set_time_mode(self, mode: int, speed_factor: float = 1.0) -> None:
        mode = TimeMode(mode)
        speed_raw = round(speed_factor / _SPEED.scale)
        if not _SPEED.minimum <= speed_raw <= _SPEED.maximum:
            low, high = _SPEED.minimum * _SPEED.scale, _SPEED.maximum * _SPEED.scale
            raise ValueError(f"speed factor {speed_factor} outside [{low}, {high}]")
        self._lib.pn_bridge_set(self._state, by_name("TIME_MODE", _KIND).address, int(mode))
        self._lib.pn_bridge_set(self._state, _SPEED.address, speed_raw)

    def set_baud(self, baud: int) -> None:
        if not self._lib.pn_bridge_set(self._state, by_name("BAUD", _KIND).address, baud):
            raise ValueError(f"baud {baud} outside the BAUD register's range")

    @property
    def credit(self) -> int:
        return self._register("CREDIT_REMAINING")

    def take_credit(self) -> bool:
        return bool(self._lib.pn_bridge_take_credit(self._state))

    def set_tick_lateness(self, last_us: int, max_us: int) -> None:
        self._call(self._lib.pn_bridge_set_lateness, _clamp_u32(last_us), _clamp_u32(max_us))

    # -- the host link ------------------------------------------------------------------------------------
    def receive_bytes(self, data: bytes) -> None:
        """Bytes from the host, in any chunking (longer inputs are passed in pieces of 64 KB - 1)."""
        for start in range(0, len(data), 0xFFFF):
            piece = data[start : start + 0xFFFF]
            self._call(self._receive, piece, len(piece))

    def take_outgoing(self) -> list[bytes]:
        frames = self._outgoing
        if not frames:
            return frames
        self._outgoing = []
        self.frames_out += len(frames)
        return frames

    def note_telemetry_dropped(self, n: int) -> None:
        self._lib.pn_bridge_note_dropped(self._state, _clamp_u32(n))

    @property
    def link_faults(self) -> tuple[int, int, int]:
        fixture = self.bus.fixture
        return (0, 0, 0) if fixture is None else fixture.link_faults

    def read_register(self, name: str) -> int:
        """A bridge register's raw value now, by name."""
        return self._register(name)

    @property
    def pending_syncs(self) -> int:
        return int(self._lib.pn_host_bridge_queue_len(self._state))

    # -- the tick -------------------------------------------------------------------------------------------
    def tick(self) -> None:
        self._call(self._tick)

    def safe_shutdown(self) -> None:
        self._call(self._lib.pn_bridge_safe_shutdown)

    def board_addresses(self) -> Sequence[int]:
        """Addresses of the actuator boards the C bridge's bus scan found."""
        return tuple(a for a in self.bus.boards)
