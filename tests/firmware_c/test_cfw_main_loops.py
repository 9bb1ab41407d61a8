"""The targets' main loops, run on the host HAL: ``pn_actuator_service`` takes the slave's writes and
answers them as the board's I2C functions do, runs the period on TICK; ``pn_bridge_service`` runs one
device tick per period the tick timer counted, in lockstep only on credit."""

from __future__ import annotations

import ctypes

from emulator.cfirmware.board import CBoard, Identity, board_library
from emulator.plant import make_plant
from protocol import i2c
from protocol.codec import encode_body
from protocol.constants import DeviceKind, Mode
from protocol.firmware import BOARD_CAPABILITIES, BOARD_ID_BASE, FIRMWARE_VERSION
from protocol.messages import ReadRequest, WriteRequest
from protocol.registers import by_name

P, U8 = ctypes.c_void_p, ctypes.c_uint8


def _lib() -> ctypes.CDLL:
    lib = board_library()
    sig = {
        "pn_host_hal_size": (ctypes.c_size_t, []),
        "pn_host_actuator_size": (ctypes.c_size_t, []),
        "pn_host_hal_init": (None, [P]),
        "pn_host_hal_sensors": (None, [P, ctypes.c_int32, ctypes.c_int16]),
        "pn_host_hal_duty": (ctypes.c_int16, [P]),
        "pn_host_hal_add_ticks": (None, [P, U8]),
        "pn_host_hal_slave_put": (U8, [P, ctypes.c_char_p, U8, U8]),
        "pn_host_hal_slave_answer": (U8, [P, ctypes.c_char_p]),
        "pn_actuator_start": (None, [P, P, U8, ctypes.POINTER(Identity)]),
        "pn_actuator_service": (None, [P, P]),
        "hal_nv_write": (U8, [P, ctypes.c_uint16, ctypes.c_char_p, ctypes.c_uint16]),
        "pn_actuator_identity": (U8, [P, U8, ctypes.POINTER(Identity)]),
    }
    for name, (restype, argtypes) in sig.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


def _buffer(size: int) -> ctypes.Array[ctypes.c_uint64]:
    return (ctypes.c_uint64 * ((size + 7) // 8))()


def test_the_actuator_loop_answers_each_write_as_the_board_does_and_runs_the_period_on_tick() -> None:
    lib = _lib()
    hal, actuator = _buffer(lib.pn_host_hal_size()), _buffer(lib.pn_host_actuator_size())
    lib.pn_host_hal_init(hal)
    lib.pn_host_hal_sensors(hal, 10_000, 124)
    major, minor, patch = FIRMWARE_VERSION
    identity = Identity(BOARD_ID_BASE + 0x10, int(BOARD_CAPABILITIES), major, minor, patch)
    lib.pn_actuator_start(actuator, hal, 0x10, ctypes.byref(identity))
    reference = CBoard(0x10)
    reference.observe(type("S", (), {"position_counts": 10_000, "force_count": 124})())  # type: ignore[arg-type]
    mode = by_name("MODE").address
    writes = [
        i2c.forward(encode_body(WriteRequest(0x10, 1, ((by_name("PWM_OPEN_LOOP").address, 90),
                                                       (by_name("MODE").address, Mode.OPEN_LOOP))))),
        i2c.forward(encode_body(ReadRequest(0x10, 2, (mode, by_name("POSITION").address)))),
        i2c.SAMPLE_WRITE,
        i2c.FEED_WRITE,
    ]  # fmt: skip
    answer = ctypes.create_string_buffer(80)
    for tx in writes:
        assert lib.pn_host_hal_slave_put(hal, tx, len(tx), 0)
        assert not lib.pn_host_hal_slave_put(hal, tx, len(tx), 0)  # one write at a time: the next is NACKed
        lib.pn_actuator_service(actuator, hal)
        n = lib.pn_host_hal_slave_answer(hal, answer)
        assert answer.raw[:n] == reference.i2c_transfer(tx)
    assert lib.pn_host_hal_duty(hal) == 0  # no period yet
    for _ in range(3):  # TICK through the slave's general call: the period runs, the duty goes out
        assert lib.pn_host_hal_slave_put(hal, i2c.TICK_CALL, 1, 1)
        lib.pn_actuator_service(actuator, hal)
        assert lib.pn_host_hal_duty(hal) == 90


def test_the_identity_block_at_the_end_of_the_store_names_the_board() -> None:
    lib = _lib()
    hal = _buffer(lib.pn_host_hal_size())
    lib.pn_host_hal_init(hal)
    identity = Identity()
    assert lib.pn_actuator_identity(hal, 0x13, ctypes.byref(identity)) == 0x13  # erased: the jumpers
    assert identity.board_id == 0x13 and not identity.capabilities & 0x0100  # not SIMULATED
    from emulator.cfirmware.avr import identity_block

    block = identity_block(0x5045_0022, 0x011F, 0x22)
    assert lib.hal_nv_write(hal, 1024 - len(block), block, len(block)) == 0
    assert lib.pn_actuator_identity(hal, 0x13, ctypes.byref(identity)) == 0x22
    assert (identity.board_id, identity.capabilities) == (0x5045_0022, 0x011F)
    damaged = bytes([block[0] ^ 1]) + block[1:]
    assert lib.hal_nv_write(hal, 1024 - len(block), damaged, len(damaged)) == 0
    assert lib.pn_actuator_identity(hal, 0x13, ctypes.byref(identity)) == 0x13


def test_the_bridge_loop_ticks_once_per_period_and_on_credit_in_lockstep() -> None:
    from emulator.bus.i2cbus import BoardSlot, I2CBus
    from emulator.cfirmware.bridge import CBridge
    from protocol.constants import TimeMode

    bridge = CBridge(I2CBus({0x10: BoardSlot(CBoard(0x10), make_plant("nonlinear", None, seed=1))}))
    lib = _lib()
    lib.pn_bridge_service.argtypes = [P, P]
    lib.pn_bridge_service.restype = None
    lib.pn_host_hal_add_ticks(bridge._hal, 3)
    lib.pn_bridge_service(bridge._state, bridge._hal)
    assert bridge.tick_count == 3  # real time: every period a tick
    bridge.set_time_mode(TimeMode.LOCKSTEP)
    lib.pn_host_hal_add_ticks(bridge._hal, 3)
    lib.pn_bridge_service(bridge._state, bridge._hal)
    assert bridge.tick_count == 3  # lockstep without credit: none
    from protocol.codec import encode
    from protocol.constants import BRIDGE_ADDRESS

    credit = by_name("CREDIT_TICKS", DeviceKind.BRIDGE).address
    bridge.receive_bytes(encode(WriteRequest(BRIDGE_ADDRESS, 1, ((credit, 2),))))
    lib.pn_host_hal_add_ticks(bridge._hal, 3)
    lib.pn_bridge_service(bridge._state, bridge._hal)
    assert bridge.tick_count == 5  # two granted, at most one per period
