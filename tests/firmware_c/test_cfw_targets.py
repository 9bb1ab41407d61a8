"""The firmware builds for the microcontroller stand-ins and fits their budgets (flash, RAM, cycles)."""

from __future__ import annotations

import pytest

from emulator.cfirmware import targets
from emulator.cfirmware.build import BuildFailed

CODEC_CYCLE_BUDGET = 60_000
"""A full request frame decoded and a full reply built: well under the 160,000-cycle (10 ms) period
that also has to hold the control tick."""
PERIOD_CYCLES = 160_000
"""One 10 ms control period of the ATmega328P at 16 MHz."""


@pytest.fixture(scope="module")
def avr() -> targets.TargetImage:
    return targets.build_image("avr")


@pytest.fixture(scope="module")
def m0() -> targets.TargetImage:
    return targets.build_image("m0")


def test_avr_image_fits_the_atmega328p(avr: targets.TargetImage) -> None:
    assert 0 < avr.flash_bytes <= targets.AVR_FLASH_LIMIT
    assert avr.static_ram_bytes > 0
    assert avr.ram_bytes <= targets.AVR_RAM_LIMIT
    assert avr.stack.path[0] == "main" and len(avr.stack.path) > 1


def test_avr_codec_cycles_and_stack_in_simavr(avr: targets.TargetImage) -> None:
    run = targets.run_simavr(avr)
    reply_length, kind = run.values
    assert kind == 0, "the measured frame did not decode"
    assert reply_length == 63, "the reply was not a full frame"
    assert 0 < run.sections[0] <= CODEC_CYCLE_BUDGET
    assert 0 < run.stack_bytes <= avr.stack.bytes, "the static stack bound must cover the stack measured"


@pytest.fixture(scope="module")
def avr_board() -> targets.TargetImage:
    return targets.build_image("avr", targets.TICK_PROGRAM)


def test_actuator_image_fits_the_atmega328p_and_its_period(avr_board: targets.TargetImage) -> None:
    assert avr_board.flash_bytes <= targets.AVR_FLASH_LIMIT
    assert avr_board.ram_bytes <= targets.AVR_RAM_LIMIT
    run = targets.run_simavr(avr_board)
    reply_length, final_mode = run.values
    assert reply_length == 12, "the full gain-bank write was not accepted (a WriteReply is 12 wire bytes)"
    assert final_mode == 4, "the tick sequence did not reach compliance mode"
    frame, tick = run.worst[0], run.worst[1]
    assert frame > 0 and tick > 0
    assert frame + tick <= PERIOD_CYCLES, f"full frame {frame} + worst tick {tick} cycles"
    assert run.stack_bytes <= avr_board.stack.bytes
    assert not [name for name in avr_board.stack.unknown if not name.startswith("__")], (
        avr_board.stack.unknown
    )


def test_m0_actuator_image_fits_a_psoc4(avr_board: targets.TargetImage) -> None:
    m0 = targets.build_image("m0", targets.TICK_PROGRAM)
    assert m0.flash_bytes <= 32 * 1024
    assert m0.static_ram_bytes + m0.stack.bytes <= 4 * 1024
    assert not [
        name for name in m0.stack.unknown if not name.startswith("__") and name not in ("memcpy", "memset")
    ]


def test_m0_image_builds_and_is_measured(m0: targets.TargetImage) -> None:
    assert 0 < m0.flash_bytes <= 32 * 1024
    assert m0.static_ram_bytes + m0.stack.bytes <= 4 * 1024
    assert m0.stack.path[:2] == ("pn_reset_handler", "main")


def test_static_stack_bound_follows_the_deepest_path() -> None:
    graph = {"main": {"a", "b"}, "a": {"c"}, "b": set(), "c": set()}
    frames = {"main": 10, "a": 4, "b": 30, "c": 20}
    bound = targets.worst_stack(graph, frames, "main", call_bytes=2)
    assert (bound.bytes, bound.path) == (10 + 2 + 30, ("main", "b"))
    frames["c"] = 40
    bound = targets.worst_stack(graph, frames, "main", call_bytes=2)
    assert (bound.bytes, bound.path) == (10 + 2 + 4 + 2 + 40, ("main", "a", "c"))


def test_recursion_and_indirect_calls_have_no_static_bound() -> None:
    with pytest.raises(BuildFailed, match="recursion"):
        targets.worst_stack({"main": {"a"}, "a": {"main"}}, {"main": 1, "a": 1}, "main", 2)
    with pytest.raises(BuildFailed, match="pointer"):
        targets.worst_stack({"main": {"a"}, "a": set()}, {"main": 1, "a": 1}, "main", 2, indirect={"a"})


def test_call_graph_and_stack_usage_parsers() -> None:
    dump = (
        "00000080 <main>:\n"
        "  80:\t0e 94 50 00 \tcall\t0xa0\t; 0xa0 <pn_crc16>\n"
        "  84:\tf1 f7       \tbrne\t.-4      \t; 0x82 <main+0x2>\n"
        "  86:\t09 95       \ticall\n"
        "000000a0 <pn_crc16>:\n"
        "  a0:\t0c 94 60 00 \tjmp\t0xc0\t; 0xc0 <pn_crc_register>\n"
    )
    graph, indirect = targets.parse_call_graph(dump)
    assert graph == {"main": {"pn_crc16"}, "pn_crc16": {"pn_crc_register"}}
    assert indirect == {"main"}
    frames = targets.parse_stack_usage(
        ["pn_codec.c:12:10:pn_crc16\t6\tstatic\nx.c:1:1:f\t8\tdynamic,bounded\n"]
    )
    assert frames == {"pn_crc16": 6, "f": 8}
    with pytest.raises(BuildFailed, match="unbounded"):
        targets.parse_stack_usage(["x.c:1:1:g\t8\tdynamic\n"])
