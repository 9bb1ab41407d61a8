"""The C actuator board against the Python one, operation by operation: writes (accepted or refused, and
why), reads, identify, ticks on arbitrary sensor counts, watchdog feeds."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.cfirmware.board import CBoard
from emulator.cfirmware.build import build_id
from emulator.firmware.board import Board
from protocol.constants import FirmwareTarget
from protocol.messages import IdentifyRequest, ReadRequest, WriteRequest
from protocol.register_map import ACTUATOR_REGISTERS
from protocol.registers import by_name

ADDRESS = 0x10
WRITABLE = [r for r in ACTUATOR_REGISTERS if r.writable]
BUILD = {by_name("FIRMWARE_TARGET").address, by_name("FIRMWARE_BUILD").address}
"""What says which firmware answers: the one place where the two boards differ, by design."""
ALL = [r.address for r in ACTUATOR_REGISTERS if r.address not in BUILD] + [0x0F, 0x3F, 0xFE]


@st.composite
def pair(draw: st.DrawFn) -> tuple[int, int]:
    reg = draw(st.sampled_from(WRITABLE))
    value = draw(
        st.one_of(
            st.integers(reg.minimum, reg.maximum),
            st.sampled_from([reg.minimum, reg.maximum, reg.default, reg.minimum - 1, reg.maximum + 1]),
        )
    )
    return reg.address, max(-(2**31), min(value, 2**31 - 1)) if reg.wire_signed else max(0, value)


modes = st.sampled_from([0, 1, 2, 3, 4, 5])
mode_write = st.tuples(st.just(by_name("MODE").address), modes)
clear = st.tuples(st.just(by_name("CLEAR_FAULTS").address), st.just(0xFF))
writes = st.lists(st.one_of(pair(), mode_write, clear), min_size=1, max_size=11)
sensors = st.tuples(st.integers(-500, 20_500), st.integers(-1024, 1023))
operation = st.one_of(
    st.tuples(st.just("write"), writes),
    st.tuples(st.just("read"), st.lists(st.sampled_from(ALL), min_size=1, max_size=11)),
    st.tuples(st.just("tick"), st.lists(sensors, min_size=1, max_size=30)),
    st.tuples(st.just("smooth"), st.integers(5, 80)),
    st.tuples(st.just("feed"), st.none()),
    st.tuples(st.just("identify"), st.none()),
)


class _Plant:
    def __init__(self) -> None:
        self.position_counts = 10_000
        self.force_count = 124
        self.duties: list[float] = []

    def step(self, duty: float) -> None:
        self.duties.append(duty)


@settings(max_examples=200, deadline=None)
@given(st.lists(operation, min_size=1, max_size=25), st.booleans())
def test_every_operation_gives_the_python_boards_result(ops: list, dead_zone: bool) -> None:
    overrides = {"PWM_DEADZONE": 30} if dead_zone else {}
    python, c = Board(ADDRESS, registers=overrides), CBoard(ADDRESS, registers=overrides)
    p_plant, c_plant = _Plant(), _Plant()
    python.observe(p_plant)  # type: ignore[arg-type]
    c.observe(c_plant)  # type: ignore[arg-type]
    seq = 0
    for kind, arg in ops:
        seq = (seq + 1) % 256
        if kind == "write":
            request = WriteRequest(ADDRESS, seq, arg)
            assert c.check_write(arg) == python.check_write(arg), arg
            assert c.handle(request) == python.handle(request), arg
        elif kind == "read":
            request = ReadRequest(ADDRESS, seq, arg)
            assert c.handle(request) == python.handle(request), arg
        elif kind == "identify":
            assert c.handle(IdentifyRequest(ADDRESS, seq)) == python.handle(IdentifyRequest(ADDRESS, seq))
        elif kind == "feed":
            python.feed_watchdog()
            c.feed_watchdog()
        else:
            steps = arg if kind == "tick" else [(10_000 + 7 * i, 120 + i % 5) for i in range(arg)]
            for counts, adc in steps:
                for plant in (p_plant, c_plant):
                    plant.position_counts, plant.force_count = counts, adc
                python.tick(p_plant)  # type: ignore[arg-type]
                c.tick(c_plant)  # type: ignore[arg-type]
                assert c.sample() == python.sample(), (counts, adc)
    assert c_plant.duties == p_plant.duties


def test_register_defaults_and_identity_equal_the_python_boards() -> None:
    python, c = Board(0x23, build=0x1234_5678), CBoard(0x23)
    readable = [r.address for r in ACTUATOR_REGISTERS if r.readable and r.address not in BUILD]
    for start in range(0, len(readable), 11):
        request = ReadRequest(0x23, 1, readable[start : start + 11])
        assert c.handle(request) == python.handle(request)
    assert c.handle(IdentifyRequest(0x23, 9)) == python.handle(IdentifyRequest(0x23, 9))
    # each says which firmware it is, and its build
    target, build = by_name("FIRMWARE_TARGET").address, by_name("FIRMWARE_BUILD").address
    assert (python.read_raw(target), python.read_raw(build)) == (FirmwareTarget.PYTHON, 0x1234_5678)
    library = Path(c._lib._name)  # the build this board runs: its cache key names its sources
    assert c.read_raw(target) == FirmwareTarget.C_HOST and c.read_raw(build) == build_id(library)
    assert library.parent.name.startswith(f"{build_id(library):08x}")


def test_an_override_outside_the_range_is_refused() -> None:
    try:
        CBoard(ADDRESS, registers={"PWM_DEADZONE": 255})
    except ValueError as exc:
        assert "PWM_DEADZONE" in str(exc)
    else:
        raise AssertionError("an out-of-range default was accepted")


def test_prbs_of_every_register_length_and_the_square_wave_equal_the_python_generators() -> None:
    names = ("PRBS_BITS", "PRBS_SEED", "PRBS_HOLD", "MODE", "EXC_KIND", "WATCHDOG_MS", "SQUARE_PERIOD",
             "SQUARE_HIGH_TICKS", "SOFT_MIN", "SOFT_MAX")  # fmt: skip
    reg = {name: by_name(name).address for name in names}
    settings = [
        [(reg["PRBS_BITS"], bits), (reg["PRBS_SEED"], 0x5A5A | 1), (reg["PRBS_HOLD"], 1)]
        for bits in range(2, 17)
    ]
    settings.append([(reg["EXC_KIND"], 1), (reg["SQUARE_PERIOD"], 7), (reg["SQUARE_HIGH_TICKS"], 5)])
    for writes in settings:
        duties = []
        for cls in (Board, CBoard):
            board, plant = cls(ADDRESS), _Plant()
            board.observe(plant)  # type: ignore[arg-type]
            common = [(reg["WATCHDOG_MS"], 0), (reg["SOFT_MIN"], 0), (reg["SOFT_MAX"], 20_000)]
            assert board.write([*writes, *common]) is None
            assert board.write([(reg["MODE"], 5)]) is None
            for _ in range(300):
                board.tick(plant)  # type: ignore[arg-type]
            duties.append(plant.duties)
        assert duties[0] == duties[1], writes
        assert len(set(duties[0])) == 2, writes  # both levels occur: the generator ran
