"""The Python firmware as the oracle of the C firmware: open-loop replay, and closed loop over every mode,
both laws, every valve handling, the PWM dither on and off, the non-volatile store and every trip: the
bytes out are identical."""

from __future__ import annotations

import functools

import pytest

from emulator.cfirmware import oracle
from protocol.codec import Decoder
from protocol.constants import ControlLaw, FaultBit, Mode
from protocol.messages import Telemetry, WriteRequest
from protocol.registers import by_name

CONTROL_LAW, DITHER = by_name("CONTROL_LAW").address, by_name("FORCE_PWM_DITHER").address


@pytest.mark.parametrize("law", [0, 1], ids=["paper", "offset_free"])
def test_open_loop_replay_gives_identical_frames_and_duties(law: int) -> None:
    scenario = oracle.paper_scenario(ticks_per_phase=200, law=law, n_boards=2)
    divergence, python, c = oracle.open_loop_replay(scenario, seed=4)
    assert divergence is None, str(divergence)
    for address in scenario.boards:
        assert c.duties[address] == python.duties[address]
        assert any(c.duties[address]), "the scenario never moved the valves"
    # every mode of the scenario ran (telemetry mode field), so every law was held against the oracle
    samples = [
        s for e in Decoder().feed(b"".join(python.frames)) if isinstance(e, Telemetry) for s in e.samples
    ]
    assert {s.mode for s in samples} >= {
        Mode.IDLE,
        Mode.POSITION,
        Mode.FORCE,
        Mode.COMPLIANCE,
        Mode.OPEN_LOOP,
    }
    assert b"".join(c.frames) == b"".join(python.frames)  # every byte, compliance setpoints included


SCENARIOS = oracle.every_scenario(ticks_per_phase=250)


@functools.cache
def closed_loop(index: int) -> tuple[oracle.Divergence | None, bytes, bytes]:
    """Scenario ``index`` on each firmware with its own plant (seed 3): the first divergence, the frames."""
    divergence, python, c = oracle.closed_loop(SCENARIOS[index], seed=3)
    return divergence, b"".join(python.frames), b"".join(c.frames)


def samples(frames: bytes) -> list:
    return [s for e in Decoder().feed(frames) if isinstance(e, Telemetry) for s in e.samples]


@pytest.mark.parametrize("index", range(len(SCENARIOS)), ids=[s.name for s in SCENARIOS])
def test_every_mode_law_and_valve_handling_gives_identical_bytes_in_closed_loop(index: int) -> None:
    # each firmware on its own plant: the same integers give the same duties, so the plants never part
    scenario = SCENARIOS[index]
    divergence, python, c = closed_loop(index)
    assert divergence is None, f"{scenario.name}: {divergence}"
    assert c == python
    got = samples(python)
    assert len(got) >= scenario.ticks - 5
    if scenario.name == "safety":
        faults = 0
        for sample in got:
            faults |= sample.faults
        assert faults & FaultBit.SOFT_LIMIT and faults & FaultBit.FORCE_LIMIT and faults & FaultBit.WATCHDOG
    elif scenario.name == "dither held":  # a whole multistep in force mode, the rod clamped
        assert sum(s.mode == Mode.FORCE for s in got) > 5_000 and not any(s.faults for s in got)
    else:  # every closed-loop mode ran under this law and valve handling
        assert {Mode.POSITION, Mode.FORCE, Mode.COMPLIANCE} <= {s.mode for s in got}


def test_the_scenarios_cover_every_mode_both_laws_every_valve_handling_and_the_dither() -> None:
    laws, dither, modes = set(), set(), set()
    for index, scenario in enumerate(SCENARIOS):
        modes |= {s.mode for s in samples(closed_loop(index)[1])}
        for frame in (f for frames in scenario.frames.values() for f in frames):
            for event in Decoder().feed(frame):
                if isinstance(event, WriteRequest):
                    values = dict(event.writes)
                    laws |= {values[CONTROL_LAW]} if CONTROL_LAW in values else set()
                    dither |= {values[DITHER]} if DITHER in values else set()
    assert modes == set(Mode)
    assert laws == {int(law) for law in ControlLaw} and dither == {0, 1}
    assert {s.name.split("valves ")[-1] for s in SCENARIOS if "valves" in s.name} == set(
        oracle.VALVE_HANDLING
    )


def test_a_divergence_is_found_and_named() -> None:
    # A C board with another PWM limit must be caught at the first tick the limit matters, not before.
    scenario = oracle.paper_scenario(ticks_per_phase=100, law=1)
    mutant = oracle.C.with_board(lambda address: oracle.CBoard(address, registers={"PWM_LIMIT": 200}))
    divergence, python, _ = oracle.open_loop_replay(scenario, seed=1, candidate=mutant)
    assert divergence is not None
    assert divergence.tick > 100  # identical while idle, until the position step
    assert max(abs(d) for d in python.duties[0x10][: divergence.tick]) <= 200
    assert "duty Python" in str(divergence) and f"tick {divergence.tick}" in str(divergence)
