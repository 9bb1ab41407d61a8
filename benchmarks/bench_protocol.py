"""Telemetry throughput and size of the wire protocol, beside a raw-struct baseline measured in the same run.

Measures, for full telemetry frames (4 board-samples each):
- encode and decode throughput in frames/s (``protocol.codec.encode``; ``Decoder.feed`` on a stream fed in
  4096-byte chunks, and byte by byte), against ``struct.pack`` / ``struct.unpack`` of exactly the same fields
  with no framing, CRC or objects;
- bytes per board-sample on the wire (frame length / samples, COBS, CRC and delimiter included);
- bytes per board-sample at 1, 2, 4 and 8 streamed boards, as the emulator's bridge sends them over 400
  ticks with the batching in time the bench's client asks for (TELEMETRY_BATCH: at 1-2 boards whole ticks
  share a frame, each sample at most 3 ticks late; the speed issue's goal: at most 16 at every count);
- how many boards fit at 100 Hz on 115200 baud (11,520 B/s at 8N1) and on 1 Mbaud, counting the real frames
  the bridge would send (frames of up to 4 samples per tick), against the raw 12-byte records.

Run: ``python3 benchmarks/bench_protocol.py [--frames N] [--repeat R]``. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import random
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.client.board_client import telemetry_batch
from emulator.assembly import build_bridge
from protocol.codec import Decoder, encode
from protocol.constants import (
    BOARD_SAMPLE_SIZE,
    BRIDGE_ADDRESS,
    DEFAULT_BAUD,
    FORCE_ADC_MAX,
    FORCE_ADC_MIN,
    FORCE_MAX_COUNTS,
    MAX_TELEMETRY_SAMPLES,
    PWM_MAX,
    STROKE_COUNTS,
    TELEMETRY_HEADER_SIZE,
    TICK_PERIOD_S,
    UART_BITS_PER_BYTE,
    DeviceKind,
    FaultBit,
    Mode,
    StatusBit,
)
from protocol.messages import BoardSample, StreamConfig, Telemetry, WriteRequest, sample_ticks
from protocol.registers import by_name

FAST_BAUD = 1_000_000
SAMPLE_RATE_HZ = round(1 / TICK_PERIOD_S)
RAW_SAMPLE = struct.Struct(">BhhhhBBB")  # the same fields as a board-sample
RAW_FRAME = struct.Struct(">I" + "BhhhhBBB" * MAX_TELEMETRY_SAMPLES)  # tick + 4 samples, nothing else
CHUNK = 4096


def make_frames(count: int, seed: int = 1) -> list[Telemetry]:
    """Full telemetry frames with plausible, varied values (deterministic)."""
    rng = random.Random(seed)
    frames = []
    for i in range(count):
        samples = tuple(
            BoardSample(
                board=0x10 + b,
                position_counts=rng.randint(0, STROKE_COUNTS),
                force_count=rng.randint(FORCE_ADC_MIN, FORCE_ADC_MAX),
                pwm=rng.randint(-PWM_MAX, PWM_MAX),
                setpoint=rng.randint(-FORCE_MAX_COUNTS, STROKE_COUNTS),
                mode=rng.choice(list(Mode)),
                status=rng.randint(0, max(StatusBit) * 2 - 1),
                faults=rng.randint(0, max(FaultBit) * 2 - 1),
            )
            for b in range(MAX_TELEMETRY_SAMPLES)
        )
        frames.append(Telemetry(BRIDGE_ADDRESS, i & 0xFF, 1000 + i, samples))
    return frames


def best_rate(work: Callable[[], int], repeat: int) -> float:
    """Best items/s over ``repeat`` runs of ``work`` (which returns the number of items it processed)."""
    best = 0.0
    for _ in range(repeat):
        start = time.perf_counter()
        items = work()
        elapsed = time.perf_counter() - start
        best = max(best, items / elapsed)
    return best


def raw_fields(frame: Telemetry) -> tuple[int, ...]:
    fields: list[int] = [frame.tick]
    for s in frame.samples:
        fields += [s.board, s.position_counts, s.force_count, s.pwm, s.setpoint, s.mode, s.status, s.faults]
    return tuple(fields)


BOARD_COUNTS = (1, 2, 4, 8)
TELEMETRY_BATCH = by_name("TELEMETRY_BATCH", DeviceKind.BRIDGE).address
GOAL_BYTES_PER_SAMPLE = 16.0
"""The speed issue's goal: at most 16 wire bytes per board-sample at any board count."""


def bridge_bytes_per_board_sample(boards: int, ticks: int = 400) -> float:
    """Telemetry bytes per board-sample that the emulator's bridge sends streaming ``boards`` boards every
    tick for ``ticks`` ticks, batched in time as the bench's client asks (TELEMETRY_BATCH); every sample's
    tick is checked to come back from the frames by the host's rule."""
    bridge = build_bridge(boards, None, "linear", seed=0)
    batch = WriteRequest(BRIDGE_ADDRESS, 1, [(TELEMETRY_BATCH, telemetry_batch(1))])
    bridge.receive_bytes(encode(batch) + encode(StreamConfig(BRIDGE_ADDRESS, 2, 1, [])))
    bridge.take_outgoing()
    sent = b""
    for _ in range(ticks):
        bridge.tick()
        sent += b"".join(bridge.take_outgoing())
    frames = Decoder().feed(sent)
    got = [(s.board, t) for f in frames for s, t in zip(f.samples, sample_ticks(f, 1), strict=True)]
    if got != [(b, t) for t in range(ticks) for b in bridge.board_addresses()]:
        raise SystemExit(f"{boards} boards: the frames do not give every sample its tick")
    return len(sent) / (boards * ticks)


def wire_bytes_per_tick(boards: int) -> int:
    """Bytes the bridge sends in one tick for ``boards`` streamed boards, from the real encoder."""
    total = 0
    sample = BoardSample(0x10, 10_000, 0, 0, 10_000, 2, 1, 0)
    for first in range(0, boards, MAX_TELEMETRY_SAMPLES):
        count = min(MAX_TELEMETRY_SAMPLES, boards - first)
        total += len(encode(Telemetry(BRIDGE_ADDRESS, 0, 0, (sample,) * count)))
    return total


def raw_bytes_per_tick(boards: int) -> int:
    """The baseline: one tick field and 12-byte records, no framing."""
    return TELEMETRY_HEADER_SIZE + BOARD_SAMPLE_SIZE * boards


def boards_that_fit(baud: int, bytes_per_tick: Callable[[int], int]) -> int:
    """Most boards whose telemetry at 100 Hz fits the link's byte rate (8N1)."""
    budget = baud / UART_BITS_PER_BYTE / SAMPLE_RATE_HZ
    boards = 0
    while bytes_per_tick(boards + 1) <= budget:
        boards += 1
    return boards


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=5000, help="telemetry frames per timed run")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per measurement (best is kept)")
    args = parser.parse_args(argv)

    frames = make_frames(args.frames)
    wire = [encode(f) for f in frames]
    stream = b"".join(wire)
    check = Decoder().feed(stream)
    if check != frames:
        print("decoder disagrees with the encoder", file=sys.stderr)
        return 1
    rates = measure_rates(frames, stream, args.repeat)
    sizes = measure_sizes(len(wire[0]))
    print_table(rates, sizes, len(wire[0]))
    by_boards = {n: bridge_bytes_per_board_sample(n) for n in BOARD_COUNTS}
    print(
        "bytes per board-sample by streamed boards: "
        + ", ".join(f"{n}: {b:.1f}" for n, b in by_boards.items())
        + f" (goal: <= {GOAL_BYTES_PER_SAMPLE:g} at every count)"
    )
    result = {
        "bytes_per_board_sample_by_boards": {str(n): b for n, b in by_boards.items()},
        "goal_bytes_per_board_sample": GOAL_BYTES_PER_SAMPLE,
        "passed_bytes": all(b <= GOAL_BYTES_PER_SAMPLE for b in by_boards.values()),
        "bytes_per_board_sample": sizes["bytes_per_sample"],
        "boards_at_115200_100hz": sizes["boards_115k"],
        "boards_at_1m_100hz": sizes["boards_1m"],
        "decode_frames_per_s": round(rates["decode"]),
        "baseline_decode_frames_per_s": round(rates["baseline_decode"]),
        "encode_frames_per_s": round(rates["encode"]),
        "baseline_encode_frames_per_s": round(rates["baseline_encode"]),
        "decode_bytewise_frames_per_s": round(rates["bytewise"]),
        "baseline_bytes_per_board_sample": sizes["baseline_bytes_per_sample"],
        "baseline_boards_at_115200_100hz": sizes["baseline_115k"],
        "baseline_boards_at_1m_100hz": sizes["baseline_1m"],
        "decode_ratio_vs_baseline": rates["decode"] / rates["baseline_decode"],
        "encode_ratio_vs_baseline": rates["encode"] / rates["baseline_encode"],
    }
    print(json.dumps(result))
    return 0


def measure_rates(frames: list[Telemetry], stream: bytes, repeat: int) -> dict[str, float]:
    """Frames/s of the codec (encode, decode in chunks, decode byte by byte) and of the raw-struct baseline
    on the same fields, best of ``repeat`` runs each."""
    chunks = [stream[i : i + CHUNK] for i in range(0, len(stream), CHUNK)]
    raw_records = [raw_fields(f) for f in frames]
    raw_stream = b"".join(RAW_FRAME.pack(*r) for r in raw_records)

    def encode_all() -> int:
        for f in frames:
            encode(f)
        return len(frames)

    def baseline_encode_all() -> int:
        pack = RAW_FRAME.pack
        for r in raw_records:
            pack(*r)
        return len(raw_records)

    def decode_all() -> int:
        decoder = Decoder()
        count = 0
        for chunk in chunks:
            count += len(decoder.feed(chunk))
        assert decoder.stats.total_errors == 0
        return count

    def decode_bytewise() -> int:
        decoder = Decoder()
        count = 0
        for i in range(0, len(stream) // 10):  # a tenth of the stream, one byte per call
            count += len(decoder.feed(stream[i : i + 1]))
        return count

    def baseline_decode_all() -> int:
        return sum(1 for _ in RAW_FRAME.iter_unpack(raw_stream))

    return {
        "encode": best_rate(encode_all, repeat),
        "baseline_encode": best_rate(baseline_encode_all, repeat),
        "decode": best_rate(decode_all, repeat),
        "bytewise": best_rate(decode_bytewise, max(1, repeat // 2)),
        "baseline_decode": best_rate(baseline_decode_all, repeat),
    }


def measure_sizes(frame_bytes: int) -> dict[str, float]:
    """Bytes per board-sample and boards that fit at 100 Hz on each link, protocol and baseline."""
    return {
        "bytes_per_sample": frame_bytes / MAX_TELEMETRY_SAMPLES,
        "baseline_bytes_per_sample": RAW_FRAME.size / MAX_TELEMETRY_SAMPLES,
        "boards_115k": boards_that_fit(DEFAULT_BAUD, wire_bytes_per_tick),
        "boards_1m": boards_that_fit(FAST_BAUD, wire_bytes_per_tick),
        "baseline_115k": boards_that_fit(DEFAULT_BAUD, raw_bytes_per_tick),
        "baseline_1m": boards_that_fit(FAST_BAUD, raw_bytes_per_tick),
    }


def print_table(rates: dict[str, float], sizes: dict[str, float], frame_bytes: int) -> None:
    """The human part of the output: each measure beside its baseline and their ratio, and the headroom."""
    needed = FAST_BAUD / UART_BITS_PER_BYTE / frame_bytes  # frames/s a saturated 1 Mbaud link carries
    print(f"telemetry frame: {MAX_TELEMETRY_SAMPLES} board-samples, {frame_bytes} bytes on the wire "
          f"(raw struct: {RAW_FRAME.size} bytes)")  # fmt: skip
    print(f"{'measure':<40} {'protocol':>14} {'raw struct':>14} {'ratio':>8}")
    rows = [
        ("encode frames/s", rates["encode"], rates["baseline_encode"]),
        ("decode frames/s (4096-byte chunks)", rates["decode"], rates["baseline_decode"]),
        ("bytes per board-sample", sizes["bytes_per_sample"], sizes["baseline_bytes_per_sample"]),
        ("boards at 100 Hz, 115200 baud", sizes["boards_115k"], sizes["baseline_115k"]),
        ("boards at 100 Hz, 1 Mbaud", sizes["boards_1m"], sizes["baseline_1m"]),
    ]
    for name, ours, base in rows:
        print(f"{name:<40} {ours:>14,.2f} {base:>14,.2f} {ours / base:>8.3f}")
    print(f"decode frames/s fed one byte per call: {rates['bytewise']:,.0f}")
    print(f"a saturated 1 Mbaud link carries {needed:,.0f} telemetry frames/s: decode has "
          f"{rates['decode'] / needed:.1f}x headroom")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
