"""The C99 firmware: in-loop speed of the three firmwares in the same run, target budgets, fuzzing.

Measures:
- in-loop speed of the firmware plus the nonlinear plant, as device seconds per wall second (x real
  time), over the paper scenario (position, force with dither, compliance, excitation, telemetry every
  tick): the ATmega328P actuator image in simavr behind the C bridge (``--firmware avr``), the host C build
  (``oracle.C``) and the Python firmware (``oracle.PYTHON``), on plants of the same seed, interleaved
  (AVR, C, Python, AVR, ...) so that a busy machine slows all alike; the median of ``--speed-repeat`` each,
  and the ratios against the Python firmware;
- the AVR image's answer times on the bus in the loop (from its own cycles at 16 MHz): the worst per
  command over the scenario, and the two heaviest writes on their own (a full gain-bank write, and a write
  of CONTROL_LAW with bank rows, which changes every bank's state gain: the board decodes the running
  mode's bank at its next tick, so the tick's worst includes that decoding), against the master's timeout;
- codec throughput in-process: the C decoder against ``protocol.codec.Decoder``;
- budgets of the ATmega328P images: the actuator (flash against the paper's chip's 16 KB, with where it
  goes read from the symbol table: libgcc's 64-bit routines, fw_tick, the register table; static RAM plus
  worst stack with its interrupts against 1 KB), the bridge at 4 boards against the ATmega328P's 32 KB /
  2 KB and the most boards it fits, the worst control tick plus a full gain-bank write in cycles against
  the 160,000 of a 10 ms period (the measurement image in simavr), and the worst tick plus the heaviest
  write;
- the Cortex-M0+ (STM32G031) images: flash, static RAM, worst stack;
- fuzzing in the sanitized build (ASan + UBSan): the codec harness and the board/I2C slave/bridge harness,
  each through libFuzzer and the standalone generator.

Run: ``python3 benchmarks/bench_firmware.py [--fuzz-inputs N] [--board-fuzz-inputs N]`` (about 5 minutes on
a loaded 2-core machine with the defaults). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from emulator.bus.i2cbus import BoardSlot, I2CBus
from emulator.cfirmware import codec as ccodec
from emulator.cfirmware import fuzz, oracle, targets
from emulator.cfirmware.avr import AvrBoard
from emulator.cfirmware.bridge import CBridge
from emulator.plant import make_plant
from protocol import i2c
from protocol.codec import Decoder, decode_body, encode, encode_body
from protocol.constants import BRIDGE_ADDRESS, MAX_TELEMETRY_SAMPLES
from protocol.messages import BoardSample, Message, ReadReply, ReadRequest, Telemetry, WriteRequest
from protocol.registers import by_name
from protocol.vectors import VECTORS

AVR = oracle.Firmware("AVR", AvrBoard, CBridge)
PERIOD_CYCLES = 160_000
BANK = ("FORCE_A1", "FORCE_A2", "FORCE_A3", "FORCE_C1", "FORCE_C2", "FORCE_C3", "FORCE_KC1", "FORCE_KC2",
        "FORCE_KC3", "FORCE_PC", "FORCE_KOB1")  # fmt: skip
LAW_AND_BANK = ("CONTROL_LAW", "PWM_LIMIT", "WATCHDOG_MS", "POSITION_A1", "POSITION_A2", "POSITION_A3",
                "POSITION_C1", "POSITION_C2", "POSITION_C3", "POSITION_KC1", "POSITION_KC2")  # fmt: skip
"""The write the paper campaign's paper_law column opens with: the law changes, so every bank is decoded."""


def telemetry_stream(count: int, seed: int = 1) -> bytes:
    """``count`` full telemetry frames back to back (deterministic values)."""
    rng = random.Random(seed)
    frames = []
    for i in range(count):
        samples = tuple(
            BoardSample(
                0x10 + j,
                rng.randint(0, 20_000),
                rng.randint(-1000, 1000),
                rng.randint(-255, 255),
                rng.randint(0, 20_000),
                2,
                0x21,
                0,
            )
            for j in range(MAX_TELEMETRY_SAMPLES)
        )
        frames.append(encode(Telemetry(BRIDGE_ADDRESS, i % 256, i, samples)))
    return b"".join(frames)


def best_rate(run: object, frames: int, repeat: int) -> float:
    """Frames per second of the fastest of ``repeat`` runs of ``run()``."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        run()  # type: ignore[operator]
        best = min(best, time.perf_counter() - start)
    return frames / best


def speed_factors(scenario: oracle.Scenario, repeat: int) -> dict[str, float]:
    """Median device seconds per wall second of the scenario in closed loop per firmware, interleaved."""
    times: dict[str, list[float]] = {"avr": [], "c": [], "python": []}
    firmwares = {"avr": AVR, "c": oracle.C, "python": oracle.PYTHON}
    for _ in range(repeat):
        for name, firmware in firmwares.items():
            start = time.perf_counter()
            oracle.closed_loop_run(firmware, scenario, seed=1)
            times[name].append(time.perf_counter() - start)
    device_s = scenario.ticks * 0.01
    return {name: device_s / statistics.median(spent) for name, spent in times.items()}


def answer_times(scenario: oracle.Scenario) -> dict[str, int]:
    """The AVR image's worst answer per command over the scenario, in us, behind the C bridge."""
    slot = BoardSlot(AvrBoard(0x10), make_plant("nonlinear", None, seed=1))
    bridge = CBridge(I2CBus({0x10: slot}))
    for tick in range(scenario.ticks):
        for frame in scenario.frames.get(tick, ()):
            bridge.receive_bytes(frame)
        bridge.tick()
        bridge.take_outgoing()
    return {i2c.Command(command).name: us for command, us in sorted(slot.worst_answer_us.items())}


def heavy_writes() -> dict[str, int]:
    """The AVR image's answer time (us) to the two heaviest writes, FORWARDed on their own."""
    board = AvrBoard(0x10, answer_timeout_us=10**6)
    board.observe(make_plant("nonlinear", None, seed=1))
    out = {}
    for label, names in (("gain_bank_write", BANK), ("law_and_bank_write", LAW_AND_BANK)):
        registers = tuple(by_name(n).address for n in names)
        answer = board.i2c_transfer(i2c.forward(_body(ReadRequest(0x10, 1, registers))))
        held = _decode(answer)
        assert isinstance(held, ReadReply), held
        pairs = tuple((v.register, v.value) for v in held.values)
        if label == "law_and_bank_write":
            pairs = ((pairs[0][0], 1 - pairs[0][1]), *pairs[1:])  # the other law
        board.i2c_transfer(i2c.forward(_body(WriteRequest(0x10, 2, pairs))))
        out[label] = board.answer_us
    return out


def _body(message: Message) -> bytes:
    return encode_body(message)


def _decode(answer: bytes | None) -> object:
    return decode_body(i2c.answer_data(answer or i2c.NOT_ANSWERED))


LONG_ARITHMETIC = re.compile(r"^__[a-z]+di\d(_\w+)?$|^__udivmod64$")
"""libgcc's 64-bit routines (__muldi3, __divdi3, __udivmod64, ...), called by the Q32 arithmetic of the
PFC states and the exact compliance terms; the inline 64-bit code is in the callers' own bytes."""


def _nm(image: targets.TargetImage, path: Path, *options: str) -> list[list[str]]:
    tool = "avr-nm" if image.target == "avr" else "arm-none-eabi-nm"
    listing = subprocess.run([tool, *options, str(path)], capture_output=True, text=True, check=True)
    return [line.split() for line in listing.stdout.splitlines()]


def flash_by_source(image: targets.TargetImage) -> dict[str, int]:
    """Where an image's flash goes: bytes per source file (``pn_fixed``: the Q32 arithmetic, ``pn_modes``:
    the tick, ``pneumo_tables``: the generated register table, ...), libgcc's 64-bit routines
    (``libgcc_64bit``) and the rest (``other``: start-up, vectors, other libgcc and avr-libc). Each text
    symbol of the linked image spans to the next one (library routines have no size of their own); a
    symbol belongs to the object file that defines it (the image's objects are beside its ``.elf``)."""
    owner: dict[str, str] = {}
    for obj in sorted(image.elf.with_suffix("").glob("*.o")):
        for parts in _nm(image, obj, "--defined-only"):
            if len(parts) == 3 and parts[1] not in "bB":  # code, and the tables kept in flash
                owner[parts[2]] = obj.stem
    text = [(int(p[0], 16), p[2]) for p in _nm(image, image.elf, "-n") if len(p) == 3 and p[1] in "tTwW"]
    text = [(at, name) for at, name in text if at < image.flash_bytes]
    shares: dict[str, int] = {}
    for (at, name), (following, _) in itertools.pairwise(text):
        kind = owner.get(name) or ("libgcc_64bit" if LONG_ARITHMETIC.match(name) else "other")
        shares[kind] = shares.get(kind, 0) + following - at
    return dict(sorted(shares.items(), key=lambda item: -item[1]))


def bridge_boards_reached() -> tuple[int, targets.TargetImage]:
    """The most boards an ATmega328P bridge image keeps within 32 KB / 2 KB, and that image."""
    fits = None
    for boards in range(4, 17):
        image = targets.build_image("avr", targets.BRIDGE, bridge_boards=boards)
        if image.flash_bytes > targets.AVR_FLASH_LIMIT or image.ram_bytes > targets.AVR_RAM_LIMIT:
            break
        fits = (boards, image)
    assert fits is not None, "the bridge does not fit at 4 boards"
    return fits


@dataclass
class Measured:
    """Everything the benchmark measured, for its report lines and its JSON."""

    repeats: int
    speeds: dict[str, float]
    answers: Any
    heavy: dict[str, int]
    c_rate: float
    py_rate: float
    actuator: Any
    bridge4: Any
    reached: int
    bridge_max: Any
    sim: Any
    codec_sim: Any
    m0: dict[str, Any]
    runs: list[Any]

    @property
    def tick(self) -> int:
        return self.sim.worst[1]

    @property
    def frame(self) -> int:
        return self.sim.worst[0]

    @property
    def heaviest(self) -> int:
        return self.heavy["law_and_bank_write"] * 16


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--speed-repeat", type=int, default=5, help="interleaved closed-loop runs per firmware"
    )
    parser.add_argument("--fuzz-inputs", type=int, default=300_000)
    parser.add_argument("--board-fuzz-inputs", type=int, default=50_000)
    return parser.parse_args()


def _fuzz_runs(inputs: int, board_inputs: int) -> list[Any]:
    """libFuzzer and the standalone generator on the codec, then on the board (ASan+UBSan)."""
    with tempfile.TemporaryDirectory() as tmp:
        corpus = fuzz.seed_corpus(Path(tmp) / "corpus", [encode(v.message) for v in VECTORS])
        runs = [fuzz.run_libfuzzer(inputs, corpus, seed=1)]
        runs.append(fuzz.run_standalone(inputs, seed=1))
        board_corpus = fuzz.seed_corpus(Path(tmp) / "board", [bytes(range(256))])
        runs.append(fuzz.run_libfuzzer(board_inputs, board_corpus, seed=1, harness="board"))
        runs.append(fuzz.run_standalone(board_inputs, seed=1, harness="board"))
    return runs


def _measure(args: argparse.Namespace) -> Measured:
    scenario = oracle.paper_scenario(ticks_per_phase=300, law=1)
    speeds = speed_factors(scenario, args.speed_repeat)
    answers = answer_times(scenario)
    heavy = heavy_writes()
    stream = telemetry_stream(args.frames)
    assert ccodec.CDecoder().count(stream) == (args.frames, args.frames)
    c_rate = best_rate(lambda: ccodec.CDecoder().count(stream), args.frames, args.repeat)
    py_rate = best_rate(lambda: Decoder().feed(stream), args.frames, args.repeat)
    actuator = targets.build_image("avr", targets.ACTUATOR)
    bridge4 = targets.build_image("avr", targets.BRIDGE, bridge_boards=4)
    reached, bridge_max = bridge_boards_reached()
    sim = targets.run_simavr(targets.build_image("avr", targets.TICK_PROGRAM))
    codec_sim = targets.run_simavr(targets.build_image("avr"))
    m0 = {name: targets.build_image("m0", name) for name in (targets.ACTUATOR, targets.BRIDGE)}
    runs = _fuzz_runs(args.fuzz_inputs, args.board_fuzz_inputs)
    return Measured(
        args.speed_repeat, speeds, answers, heavy, c_rate, py_rate, actuator, bridge4, reached,
        bridge_max, sim, codec_sim, m0, runs,
    )  # fmt: skip


def _lines(m: Measured) -> list[str]:
    speeds, actuator, bridge4, heavy = m.speeds, m.actuator, m.bridge4, m.heavy
    shares = flash_by_source(actuator)
    ratio_avr, ratio_c = speeds["avr"] / speeds["python"], speeds["c"] / speeds["python"]
    over = actuator.flash_bytes - targets.AVR_BUDGET_FLASH
    lines = [
        f"in the loop, device s per wall s (median of {m.repeats}, interleaved): "
        f"AVR image {speeds['avr']:.1f}x, host C {speeds['c']:.1f}x, Python {speeds['python']:.1f}x "
        f"(AVR/Python {ratio_avr:.2f}, C/Python {ratio_c:.2f})",
        f"AVR answer times in the loop (us, worst per command): {m.answers}",
        f"AVR answer times of the heaviest writes: gain bank {heavy['gain_bank_write']} us, CONTROL_LAW "
        f"with bank rows {heavy['law_and_bank_write']} us; the master's timeout {i2c.ANSWER_TIMEOUT_US} us",
        f"codec decode: C {m.c_rate:,.0f} frames/s, Python {m.py_rate:,.0f} (C/Python "
        f"{m.c_rate / m.py_rate:.1f})",
        f"ATmega328P actuator: flash {actuator.flash_bytes} B (budget {targets.AVR_BUDGET_FLASH}), "
        f"static RAM {actuator.static_ram_bytes} B + worst stack {actuator.stack.bytes} B "
        f"= {actuator.ram_bytes} B (budget {targets.AVR_BUDGET_RAM}); deepest interrupt "
        f"{' > '.join(actuator.stack.interrupt)}",
        "ATmega328P actuator flash by source (B): "
        + ", ".join(f"{name} {size:,}" for name, size in shares.items())
        + ("" if over <= 0 else f"; {over:,} B over the budget"),
        f"ATmega328P bridge at 4 boards: flash {bridge4.flash_bytes} B, RAM {bridge4.ram_bytes} B "
        f"(of {targets.AVR_FLASH_LIMIT} / {targets.AVR_RAM_LIMIT}); fits up to {m.reached} boards "
        f"({m.bridge_max.ram_bytes} B of RAM)",
        f"ATmega328P cycles: worst fw_tick {m.tick:,} + full gain-bank write {m.frame:,} = "
        f"{m.tick + m.frame:,} of {PERIOD_CYCLES:,}; with the heaviest write ({m.heaviest:,}): "
        f"{m.tick + m.heaviest:,}; codec alone {m.codec_sim.sections[0]:,}",
    ]
    for name, image in m.m0.items():
        lines.append(
            f"Cortex-M0+ (STM32G031) {name}: flash {image.flash_bytes} B, static RAM "
            f"{image.static_ram_bytes} B, worst stack {image.stack.bytes} B"
        )
    for run in m.runs:
        lines.append(
            f"fuzz ({run.engine}, ASan+UBSan): {run.inputs:,} inputs, {run.crashes} crashes, "
            f"{run.seconds:.1f} s"
        )
    return lines


def _result(m: Measured) -> dict[str, Any]:
    speeds, actuator, bridge4, runs = m.speeds, m.actuator, m.bridge4, m.runs
    bridge4_fits = (
        bridge4.flash_bytes <= targets.AVR_FLASH_LIMIT and bridge4.ram_bytes <= targets.AVR_RAM_LIMIT
    )
    return {
        "avr_speed_factor": round(speeds["avr"], 2),
        "c_speed_factor": round(speeds["c"], 2),
        "python_speed_factor": round(speeds["python"], 2),
        "avr_over_python_speed": round(speeds["avr"] / speeds["python"], 3),
        "c_over_python_speed": round(speeds["c"] / speeds["python"], 3),
        "avr_answer_us_worst": m.answers,
        "avr_answer_us_gain_bank_write": m.heavy["gain_bank_write"],
        "avr_answer_us_law_and_bank_write": m.heavy["law_and_bank_write"],
        "answer_timeout_us": i2c.ANSWER_TIMEOUT_US,
        "c_decode_frames_per_s": round(m.c_rate),
        "python_decode_frames_per_s": round(m.py_rate),
        "avr_actuator_flash_bytes": actuator.flash_bytes,
        "avr_actuator_flash_budget": targets.AVR_BUDGET_FLASH,
        "avr_actuator_flash_within_budget": actuator.flash_bytes <= targets.AVR_BUDGET_FLASH,
        "avr_actuator_flash_over_budget_bytes": max(actuator.flash_bytes - targets.AVR_BUDGET_FLASH, 0),
        "avr_actuator_flash_by_source": flash_by_source(actuator),
        "avr_actuator_sram_bytes": actuator.static_ram_bytes,
        "avr_actuator_stack_bytes": actuator.stack.bytes,
        "avr_actuator_ram_bytes": actuator.ram_bytes,
        "avr_actuator_ram_budget": targets.AVR_BUDGET_RAM,
        "avr_actuator_ram_within_budget": actuator.ram_bytes <= targets.AVR_BUDGET_RAM,
        "avr_bridge_4_flash_bytes": bridge4.flash_bytes,
        "avr_bridge_4_ram_bytes": bridge4.ram_bytes,
        "avr_bridge_4_fits": bridge4_fits,
        "avr_bridge_boards_reached": m.reached,
        "avr_cycles_per_tick": m.tick,
        "avr_cycles_per_frame": m.frame,
        "avr_tick_plus_frame_within_period": m.tick + m.frame <= PERIOD_CYCLES,
        "avr_cycles_heaviest_write": m.heaviest,
        "avr_tick_plus_heaviest_within_period": m.tick + m.heaviest <= PERIOD_CYCLES,
        "avr_stack_measured_bytes": m.sim.stack_bytes,
        "avr_cycles_codec_frame": m.codec_sim.sections[0],
        "m0_actuator_flash_bytes": m.m0[targets.ACTUATOR].flash_bytes,
        "m0_actuator_ram_bytes": m.m0[targets.ACTUATOR].ram_bytes,
        "m0_bridge_flash_bytes": m.m0[targets.BRIDGE].flash_bytes,
        "m0_bridge_ram_bytes": m.m0[targets.BRIDGE].ram_bytes,
        "fuzz_inputs": sum(r.inputs for r in runs),
        "fuzz_crashes": sum(r.crashes for r in runs),
        "fuzz_board_inputs": runs[2].inputs + runs[3].inputs,
    }


def main() -> int:
    measured = _measure(_arguments())
    print("\n".join(_lines(measured)))
    result = _result(measured)
    print(json.dumps(result))
    return 0 if result["fuzz_crashes"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
