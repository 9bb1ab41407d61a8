"""Compile the C plant (``emulator/cplant/src``) with the system C compiler, once per source hash.

The same cache as the C firmware's (:func:`emulator.cfirmware.build.cached_build`: a directory named by a
hash of every input, moved into place atomically, so concurrent first uses never see half a library), with
its own flags: the plant must give the Python plant's results to rounding, so the compiler may not contract
``a * b + c`` into a fused multiply-add or reorder floating-point arithmetic (``-ffp-contract=off``, no
``-ffast-math``). A missing compiler is the firmware build's ``CompilerMissing``, naming what to install.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

from emulator.cfirmware.build import cached_build, compiler_identity, find_compiler, run_compiler

SOURCES: Final = Path(__file__).parent / "src"
"""The plant's C sources (package data: an installed emulator compiles them on first use)."""
LIBRARY_NAME: Final = "libpneumo_plant.so"
CFLAGS: Final = (
    "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fPIC", "-shared",
    "-ffp-contract=off", "-fno-fast-math",
)  # fmt: skip
"""Strict IEEE double arithmetic in the source's order: what makes the C plant match the Python one."""


def source_files() -> dict[str, bytes]:
    """File name -> content of every .c/.h of the plant."""
    return {path.name: path.read_bytes() for path in sorted(SOURCES.glob("*.[ch]"))}


def build_plant_library(compiler: str | None = None) -> Path:
    """The shared library of the current plant sources, built if not cached."""
    cc = find_compiler(compiler)
    files = source_files()
    key = [compiler_identity(cc), " ".join(CFLAGS).encode()]
    key += [name.encode() + content for name, content in files.items()]

    def produce(directory: Path) -> None:
        sources = [SOURCES / name for name in files if name.endswith(".c")]
        run_compiler([cc, *CFLAGS, "-I", SOURCES, "-o", directory / LIBRARY_NAME, *sources, "-lm"])

    return cached_build("plant", key, produce, LIBRARY_NAME)
