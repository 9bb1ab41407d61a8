"""The HAL glue: one actuator period through the host HAL is fw_tick on the sensors, duty to the valves."""

from __future__ import annotations

import ctypes

from emulator.cfirmware.board import CBoard, board_library
from protocol.constants import Mode
from protocol.registers import by_name


def test_a_period_through_the_hal_reads_the_sensors_and_drives_the_valves() -> None:
    lib = board_library()
    lib.pn_host_hal_size.restype = ctypes.c_size_t
    lib.pn_host_hal_sensors.argtypes = [ctypes.c_void_p, ctypes.c_int32, ctypes.c_int16]
    lib.pn_host_hal_duty.argtypes = [ctypes.c_void_p]
    lib.pn_host_hal_duty.restype = ctypes.c_int16
    lib.pn_actuator_period.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.pn_actuator_period.restype = ctypes.c_int16
    hal = (ctypes.c_uint64 * ((lib.pn_host_hal_size() + 7) // 8))()
    via_hal, direct = CBoard(0x10), CBoard(0x10)
    writes = [(by_name("PWM_OPEN_LOOP").address, -77), (by_name("MODE").address, Mode.OPEN_LOOP)]
    for board in (via_hal, direct):
        assert board.write(writes) is None

    class Sensors:
        position_counts = 9_000
        force_count = 130
        duty = 0

        def step(self, duty: float) -> None:
            self.duty = int(duty)

    plant = Sensors()
    for tick in range(5):
        lib.pn_host_hal_sensors(hal, 9_000 + tick, 130)
        plant.position_counts = 9_000 + tick
        duty = lib.pn_actuator_period(via_hal._state, hal)
        direct.tick(plant)  # type: ignore[arg-type]
        assert duty == lib.pn_host_hal_duty(hal) == plant.duty
        assert via_hal.sample() == direct.sample()
    assert plant.duty == -77
