"""Fuzzing the C firmware in its sanitized build (AddressSanitizer + UndefinedBehaviorSanitizer).

Two harnesses, each with its invariants described in its file: ``decoder`` (``firmware/tests/
fuzz_decoder.c``: the codec) and ``board`` (``firmware/tests/fuzz_board.c``: two actuator boards, their I2C
slave side and the bridge in front of them, driven by scripts of transactions, periods and host frames).
Two engines over each: libFuzzer from the distribution's clang (``clang -fsanitize=fuzzer``, runtime from
libclang-rt-14-dev), seeded with one valid frame of every message type, and a standalone driver that
generates its inputs itself. Both stop at the first violation (a crash); a run returns how many inputs it
fed.
"""

from __future__ import annotations

import re
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from emulator.cfirmware.build import (
    SANITIZE_FLAGS,
    WARNINGS,
    SourceTree,
    cached_build,
    compiler_identity,
    find_compiler,
    firmware_dir,
    generated_files,
    run_compiler,
    source_files,
    write_generated,
)

HARNESSES: Final = {
    "decoder": ("tests/fuzz_decoder.c",),
    "board": ("tests/fuzz_board.c", "app/pn_bridge.c"),
}
"""Harness -> its file and what it links beyond firmware/src (relative to firmware/)."""
HARNESS: Final = HARNESSES["decoder"][0]
FUZZ_FLAGS: Final = (*WARNINGS, "-O1", "-g", *SANITIZE_FLAGS)


@dataclass(frozen=True, slots=True)
class FuzzRun:
    """One fuzzing run: the engine, inputs fed, crashes found (a run stops at the first), seconds."""

    engine: str
    inputs: int
    crashes: int
    seconds: float
    output: str


def _build(engine: str, harness: str = "decoder") -> Path:
    cc = find_compiler("clang" if engine == "libfuzzer" else None)
    root = firmware_dir()
    extra = HARNESSES[harness]
    files = source_files(root, ("include", "src", "tests", "app"))
    generated = generated_files()
    flags = (*FUZZ_FLAGS, "-fsanitize=fuzzer" if engine == "libfuzzer" else "-DPN_FUZZ_STANDALONE")
    key = [
        compiler_identity(cc),
        " ".join(flags).encode(),
        *(name.encode() + content for name, content in sorted(files.items())),
        *(name.encode() + text.encode() for name, text in sorted(generated.items())),
    ]

    def produce(directory: Path) -> None:
        tree = SourceTree(root, write_generated(directory / "generated", generated))
        includes = [f"-I{d}" for d in tree.include_dirs]
        run_compiler([cc, *flags, *includes, "-o", directory / "fuzz", *tree.sources(*extra)])

    return cached_build(f"fuzz-{engine}-{harness}", key, produce, "fuzz")


def seed_corpus(directory: Path, frames: list[bytes]) -> Path:
    """Write one file per seed frame into ``directory`` (libFuzzer mutates from these)."""
    directory.mkdir(parents=True, exist_ok=True)
    for index, frame in enumerate(frames):
        (directory / f"seed-{index:03d}").write_bytes(frame)
    return directory


def run_standalone(inputs: int, seed: int = 1, split_every: int = 64, harness: str = "decoder") -> FuzzRun:
    """The standalone driver (gcc or cc) of ``harness`` over ``inputs`` generated inputs."""
    binary = _build("standalone", harness)
    start = time.perf_counter()
    result = subprocess.run([str(binary), str(inputs), str(seed), str(split_every)],
                            capture_output=True, text=True, check=False)  # fmt: skip
    seconds = time.perf_counter() - start
    match = re.search(r"fuzz_inputs (\d+) crashes 0", result.stdout)
    if result.returncode == 0 and match:
        return FuzzRun("standalone", int(match[1]), 0, seconds, result.stdout)
    return FuzzRun("standalone", 0, 1, seconds, result.stdout + result.stderr)


def run_libfuzzer(
    runs: int, corpus: Path, seed: int = 1, max_seconds: int = 0, harness: str = "decoder"
) -> FuzzRun:
    """libFuzzer on ``harness`` for ``runs`` inputs (or ``max_seconds``) from the seed ``corpus``."""
    binary = _build("libfuzzer", harness)
    max_len = 512 if harness == "decoder" else 2048
    args = [str(binary), f"-runs={runs}", f"-seed={seed}", "-timeout=5", "-rss_limit_mb=1024"]
    args.append(f"-max_len={max_len}")
    if max_seconds:
        args.append(f"-max_total_time={max_seconds}")
    start = time.perf_counter()
    result = subprocess.run(
        [*args, str(corpus)], capture_output=True, text=True, check=False, cwd=corpus.parent
    )
    seconds = time.perf_counter() - start
    done = re.search(r"Done (\d+) runs", result.stderr)
    if result.returncode == 0 and done:
        return FuzzRun("libfuzzer", int(done[1]), 0, seconds, result.stderr[-2000:])
    return FuzzRun("libfuzzer", 0, 1, seconds, result.stderr[-4000:])
