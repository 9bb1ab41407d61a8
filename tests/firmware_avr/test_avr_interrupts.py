"""Interrupts during frame handling: the flashable actuator image in simavr handles frames while its
encoder interrupts arrive at random points (more than 10^4 of them over the test), while the master polls
it for the answer (NACKed until it has answered: it keeps one write in flight) and while a general call
arrives in the middle of a request (its TWI interrupt, taken into the general calls' ring); nothing is
corrupted: every answer is the host C build's answer to the same transaction, every edge is counted, and
the general call takes effect after the request it interrupted."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest

from emulator.cfirmware import build
from emulator.cfirmware.avr import AvrBoard
from emulator.cfirmware.board import CBoard
from emulator.cfirmware.simavr import CYCLES_PER_US, Status
from emulator.plant import make_plant
from protocol import i2c
from protocol.codec import encode_body
from protocol.constants import DeviceKind
from protocol.messages import ReadRequest, WriteRequest
from protocol.registers import REGISTER_TABLES, by_name

FRAMES = 120
EDGES_PER_FRAME = 100
MIN_GAP_CYCLES = 400
"""Edges never closer than an interrupt's latency (pn_hal_avr.h: the edge handler's limit)."""


def _requests(rng: random.Random) -> list[bytes]:
    """Transactions of every kind a board handles, the heavy ones (bank writes) most."""
    # every readable register but the two that say which firmware answers (they differ by design)
    regs = [
        r
        for r in REGISTER_TABLES[DeviceKind.ACTUATOR]
        if r.readable and r.name not in ("FIRMWARE_TARGET", "FIRMWARE_BUILD")
    ]
    bank = [
        by_name(f"COMPLIANCE_{n}") for n in ("A1", "A2", "A3", "C1", "C2", "C3", "KC1", "KC2", "KC3", "PC")
    ]
    out: list[bytes] = []
    for seq in range(FRAMES):
        kind = seq % 4
        if kind == 0:  # a gain-bank write (accepted or refused, by range)
            pairs = tuple((r.address, r.default + rng.randint(-3, 3)) for r in bank)
            out.append(i2c.forward(encode_body(WriteRequest(0x10, seq % 256, pairs))))
        elif kind == 1:
            picked = tuple(r.address for r in rng.sample(regs, 11))
            out.append(i2c.forward(encode_body(ReadRequest(0x10, seq % 256, picked))))
        elif kind == 2:
            pairs = [(by_name("POSITION_SETPOINT").address, rng.randint(0, 20000)),
                     (by_name("PWM_LIMIT").address, rng.randint(0, 255))]  # fmt: skip
            out.append(i2c.pack_pairs(i2c.Command.CHECK if rng.random() < 0.5 else i2c.Command.APPLY,
                                      DeviceKind.ACTUATOR, pairs))  # fmt: skip
        else:
            out.append(i2c.SAMPLE_WRITE)
    return out


class _Sensors:
    """What the pins show at a tick: the count the edges made, the plant's force; the duty is dropped."""

    def __init__(self, counts: int, force: int) -> None:
        self.position_counts = counts
        self.force_count = force

    def step(self, duty: float) -> None:
        del duty

    def control_mode_changed(self) -> None:
        """Nothing to restart."""


def _run(frames: int) -> int:
    """Drive ``frames`` requests with interrupts at random points, each followed by a control period on
    both boards and their samples compared; returns the interrupt points."""
    rng = random.Random(23)
    avr, reference = AvrBoard(0x10), CBoard(0x10)
    plant = make_plant("nonlinear", None, seed=1)
    avr.observe(plant)
    reference.observe(plant)
    sim = avr._sim
    poll, timeout = i2c.POLL_US * CYCLES_PER_US, i2c.ANSWER_TIMEOUT_US * CYCLES_PER_US
    counts = plant.position_counts
    points = 0
    for index, tx in enumerate(_requests(rng)[:frames]):
        # edges at random points over the next ~10 ms: the request's whole handling and its polls
        gaps = [rng.randint(MIN_GAP_CYCLES, 3200) for _ in range(EDGES_PER_FRAME)]
        steps = [rng.choice((-1, 1)) for _ in range(EDGES_PER_FRAME)]
        sim.script_encoder(steps, gaps)
        assert sim.write_transaction(0x10, tx, poll, timeout) is Status.ACK
        interrupted = index % 5 == 0
        if interrupted:  # a LATENESS general call lands in the ring while the request is handled
            sim.run(rng.randint(200, 20_000))
            call = i2c.lateness_call(1000 + index, 1000 + index, False)
            assert sim.write_transaction(0, call, poll, timeout) is Status.ACK
        status, answer, _ = sim.read_answer(0x10, poll, timeout)
        expected = reference.i2c_transfer(tx)
        assert status is Status.ACK and answer == expected, (
            f"request {index}: {answer.hex()} != {expected.hex()}"
        )
        if interrupted:
            reference.i2c_general_call(call)
        sim.run(sum(gaps))  # the rest of the edges
        counts += sum(steps)
        points += EDGES_PER_FRAME
        # a period on both: the image reads the count its interrupts made, the host build is given it
        sensors = _Sensors(counts, plant.force_count)
        for board in (avr, reference):
            assert board.i2c_general_call(i2c.TICK_CALL)
            board.tick(sensors)  # type: ignore[arg-type]
        got, want = avr.i2c_transfer(i2c.SAMPLE_WRITE), reference.i2c_transfer(i2c.SAMPLE_WRITE)
        assert got == want, f"after request {index}: sample {got!r} != {want!r} (count {counts})"
    assert avr.read_raw(by_name("POSITION").address) == counts
    return points


def test_frames_survive_interrupts_at_random_points() -> None:
    assert _run(FRAMES) >= 10_000


def test_a_frame_handled_with_interrupts_off_is_caught(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A mutant that handles each transaction inside a critical section (as an interrupt handler doing the
    # work would): the edges that arrive meanwhile are lost, and the test above must say so.
    root = tmp_path / "firmware"
    shutil.copytree(build.firmware_dir(), root)
    app = root / "app" / "pn_actuator.c"
    text = app.read_text()
    call = "hal_i2c_slave_answer_end(hal, pn_board_i2c_transfer(&a->board, w->data, w->len, answer));"
    assert call in text
    app.write_text(text.replace(call, f"{{ pn_irq_state_t s = hal_irq_save(); {call} hal_irq_restore(s); }}"))
    monkeypatch.setenv(build.FIRMWARE_ENV, str(root))
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    with pytest.raises(AssertionError, match=r"after request \d+: sample"):
        _run(8)
