"""A short fuzz of the sanitized C codec (the 10^6-input run is benchmarks/bench_firmware.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from emulator.cfirmware import build, fuzz
from protocol.codec import encode
from protocol.vectors import VECTORS


def test_standalone_driver_survives_generated_inputs() -> None:
    run = fuzz.run_standalone(30_000, seed=7, split_every=32)
    assert run.crashes == 0, run.output
    assert run.inputs == 30_000
    # the generator reaches every outcome an attacker can produce, intact-frame refusals included
    counts = dict(line.split()[1:] for line in run.output.splitlines() if line.startswith("events "))
    for kind in ("ok", "cobs_error", "bad_crc", "oversize", "length_mismatch", "unknown_message",
                 "bad_payload_length", "bad_address"):  # fmt: skip
        assert int(counts[kind]) > 0, kind


def test_libfuzzer_survives_mutations_of_every_message_type(tmp_path: Path) -> None:
    seeds = [encode(v.message) for v in VECTORS]
    run = fuzz.run_libfuzzer(40_000, fuzz.seed_corpus(tmp_path / "corpus", seeds), seed=3)
    assert run.crashes == 0, run.output
    assert run.inputs == 40_000


def test_a_bug_in_the_codec_is_found(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A mutant whose COBS decoder reads one byte past the frame: the fuzz must report it.
    root = tmp_path / "firmware"
    shutil.copytree(build.firmware_dir(), root)
    codec = root / "src" / "pn_codec.c"
    text = codec.read_text()
    assert "(uint16_t)read + code > len" in text
    codec.write_text(text.replace("(uint16_t)read + code > len", "(uint16_t)read + code > len + 1u"))
    monkeypatch.setenv(build.FIRMWARE_ENV, str(root))
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    run = fuzz.run_standalone(5_000, seed=7, split_every=0)
    assert run.crashes == 1
