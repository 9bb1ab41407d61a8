"""The Python firmware as the oracle of the C firmware: open-loop replay and closed loop."""

from __future__ import annotations

import pytest

from emulator.cfirmware import oracle
from protocol.codec import Decoder
from protocol.constants import Mode
from protocol.messages import Telemetry


@pytest.mark.parametrize("law", [0, 1], ids=["paper", "offset_free"])
def test_open_loop_replay_gives_identical_frames_and_duties(law: int) -> None:
    scenario = oracle.paper_scenario(ticks_per_phase=300, law=law, n_boards=2)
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


@pytest.mark.parametrize("seed", [1, 2])
def test_closed_loop_duties_stay_within_one_count(seed: int) -> None:
    scenario = oracle.paper_scenario(ticks_per_phase=300, law=1)
    divergence, python, c = oracle.closed_loop(scenario, seed=seed)
    if divergence is not None:
        print(divergence)
    assert divergence is None, str(divergence)
    # the position step response (phase 1: 100 mm -> 150 mm) is the same
    counts_p, counts_c = python.counts[0x10], c.counts[0x10]
    mp = oracle.step_metrics(counts_p, 1 + 300, 1 + 600, 15_000)
    mc = oracle.step_metrics(counts_c, 1 + 300, 1 + 600, 15_000)
    assert mp.rise_ticks == pytest.approx(mc.rise_ticks, rel=0.02)
    assert mp.settling_ticks == pytest.approx(mc.settling_ticks, rel=0.02)
    assert mp.ess_percent == pytest.approx(mc.ess_percent, abs=0.02)


def test_a_divergence_is_found_and_named() -> None:
    # A C board with another PWM limit must be caught at the first tick the limit matters, not before.
    scenario = oracle.paper_scenario(ticks_per_phase=100, law=1)
    mutant = oracle.C.with_board(lambda address: oracle.CBoard(address, registers={"PWM_LIMIT": 200}))
    divergence, python, _ = oracle.open_loop_replay(scenario, seed=1, candidate=mutant)
    assert divergence is not None
    assert divergence.tick > 100  # identical while idle, until the position step
    assert max(abs(d) for d in python.duties[0x10][: divergence.tick]) <= 200
    assert "duty Python" in str(divergence) and f"tick {divergence.tick}" in str(divergence)
