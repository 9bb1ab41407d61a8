"""The C99 firmware: speed against the Python implementation in the same run, target budgets, 10^6 fuzz.

Measures:
- in-process speed of the firmware plus the nonlinear plant, as device seconds per wall second (the speed
  factor): the C bridge and board (``oracle.C``: ``CBridge`` and ``CBoard`` on the emulated I2C bus) and the
  Python ones (``oracle.PYTHON``) on plants of the same seed, in the same run, over the paper scenario
  (position, force, compliance, excitation, telemetry every tick);
- codec throughput in-process: the C decoder (host build, whole buffer decoded in C) against
  ``protocol.codec.Decoder`` on the same stream of full telemetry frames, and the C decoder through the
  Python-event wrapper (what an emulator pays per frame);
- the ATmega328P actuator image: flash, static RAM, worst stack (static bound from -fstack-usage over the
  call graph, and the stack simavr saw), the worst control tick over every closed-loop mode and law and
  one full gain-bank WriteRequest handled, in cycles;
- the Cortex-M0+ actuator image: flash, static RAM, worst stack;
- fuzzing in the sanitized build (ASan + UBSan): libFuzzer for --fuzz-inputs runs from one seed frame of
  every message type, and the standalone generator for the same count.

Run: ``python3 benchmarks/bench_firmware.py [--frames N] [--fuzz-inputs N]``. The last line is one JSON
object.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from emulator.cfirmware import codec as ccodec
from emulator.cfirmware import fuzz, oracle, targets
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, MAX_TELEMETRY_SAMPLES
from protocol.messages import BoardSample, Telemetry
from protocol.vectors import VECTORS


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


def speed_factors(scenario: oracle.Scenario, repeat: int) -> tuple[float, float]:
    """Device seconds per wall second of the scenario in closed loop, C and Python board, runs interleaved
    (C, Python, C, ...) so that a busy machine slows both alike; the best of ``repeat`` each."""
    best = {oracle.C: float("inf"), oracle.PYTHON: float("inf")}
    for _ in range(repeat):
        for firmware in best:
            start = time.perf_counter()
            oracle.closed_loop_run(firmware, scenario, seed=1)
            best[firmware] = min(best[firmware], time.perf_counter() - start)
    device_s = scenario.ticks * 0.01
    return device_s / best[oracle.C], device_s / best[oracle.PYTHON]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--speed-repeat", type=int, default=9, help="interleaved closed-loop runs per firmware"
    )
    parser.add_argument("--fuzz-inputs", type=int, default=1_000_000)
    args = parser.parse_args()

    scenario = oracle.paper_scenario(ticks_per_phase=300, law=1)
    divergence, _, _ = oracle.closed_loop(scenario, seed=1)
    c_speed, python_speed = speed_factors(scenario, args.speed_repeat)

    stream = telemetry_stream(args.frames)
    c_events = ccodec.CDecoder().count(stream)
    assert c_events == (args.frames, args.frames), c_events
    assert len(Decoder().feed(stream)) == args.frames
    c_rate = best_rate(lambda: ccodec.CDecoder().count(stream), args.frames, args.repeat)
    py_rate = best_rate(lambda: Decoder().feed(stream), args.frames, args.repeat)
    wrapped_rate = best_rate(lambda: ccodec.CDecoder().feed(stream), args.frames, 1)

    avr = targets.build_image("avr", targets.TICK_PROGRAM)
    sim = targets.run_simavr(avr)
    m0 = targets.build_image("m0", targets.TICK_PROGRAM)
    codec_sim = targets.run_simavr(targets.build_image("avr"))

    with tempfile.TemporaryDirectory() as tmp:
        corpus = fuzz.seed_corpus(Path(tmp) / "corpus", [encode(v.message) for v in VECTORS])
        libfuzzer = fuzz.run_libfuzzer(args.fuzz_inputs, corpus, seed=1)
    standalone = fuzz.run_standalone(args.fuzz_inputs, seed=1)

    print(f"firmware + nonlinear plant, device s per wall s: C {c_speed:.1f}x, Python {python_speed:.1f}x "
          f"(C/Python {c_speed / python_speed:.2f}); closed-loop oracle: "
          f"{divergence or 'no divergence'}")  # fmt: skip
    print(f"{'codec decode, frames/s':<48} {'C':>14} {'Python':>14} {'C/Python':>9}")
    ratio = c_rate / py_rate
    print(f"{'full telemetry frames, in-process':<48} {c_rate:>14,.0f} {py_rate:>14,.0f} {ratio:>9.1f}")
    print(f"{'  C through the Python-event wrapper':<48} {wrapped_rate:>14,.0f}")
    print(f"ATmega328P: flash {avr.flash_bytes} B of {targets.AVR_FLASH_LIMIT}, static RAM "
          f"{avr.static_ram_bytes} B, worst stack {avr.stack.bytes} B (simavr saw {sim.stack_bytes} B; "
          f"path {' > '.join(avr.stack.path)}), RAM total {avr.ram_bytes} B of "
          f"{targets.AVR_RAM_LIMIT}")  # fmt: skip
    tick, frame = sim.worst[1], sim.worst[0]
    print(f"ATmega328P: worst fw_tick {tick:,} cycles + full gain-bank write {frame:,} = {tick + frame:,} of "
          f"160,000 (10 ms at 16 MHz); codec alone, full frame in + full reply out: "
          f"{codec_sim.sections[0]:,}")  # fmt: skip
    print(f"Cortex-M0+: flash {m0.flash_bytes} B, static RAM {m0.static_ram_bytes} B, "
          f"worst stack {m0.stack.bytes} B")  # fmt: skip
    for run in (libfuzzer, standalone):
        print(f"fuzz ({run.engine}, ASan+UBSan): {run.inputs:,} inputs, {run.crashes} crashes, "
              f"{run.seconds:.1f} s")  # fmt: skip
    result = {
        "c_speed_factor": round(c_speed, 2),
        "c_over_python_speed": round(c_speed / python_speed, 3),
        "python_speed_factor": round(python_speed, 2),
        "closed_loop_divergence_tick": None if divergence is None else divergence.tick,
        "c_decode_frames_per_s": round(c_rate),
        "python_decode_frames_per_s": round(py_rate),
        "c_wrapped_decode_frames_per_s": round(wrapped_rate),
        "codec_c_over_python": c_rate / py_rate,
        "avr_flash_bytes": avr.flash_bytes,
        "avr_sram_bytes": avr.static_ram_bytes,
        "avr_stack_bytes": avr.stack.bytes,
        "avr_stack_measured_bytes": sim.stack_bytes,
        "avr_cycles_per_tick": tick,
        "avr_cycles_per_frame": frame,
        "avr_cycles_codec_frame": codec_sim.sections[0],
        "m0_flash_bytes": m0.flash_bytes,
        "m0_sram_bytes": m0.static_ram_bytes,
        "m0_stack_bytes": m0.stack.bytes,
        "fuzz_inputs": libfuzzer.inputs + standalone.inputs,
        "fuzz_crashes": libfuzzer.crashes + standalone.crashes,
        "fuzz_libfuzzer_inputs": libfuzzer.inputs,
        "fuzz_standalone_inputs": standalone.inputs,
    }
    print(json.dumps(result))
    slower = c_speed < python_speed
    if slower:
        print("the C firmware plus plant ran slower than the Python one", file=sys.stderr)
    return 0 if result["fuzz_crashes"] == 0 and not slower else 1


if __name__ == "__main__":
    sys.exit(main())
