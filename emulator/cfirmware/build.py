"""Compile the C99 firmware (``firmware/``) with the system C compiler, once per source hash.

The generated headers (``pneumo_protocol.h`` from ``protocol.c_header``, ``pneumo_tables.h/.c`` from
``protocol.c_tables``) are rendered from the importable ``protocol`` package at build time, so the C
tables always describe the register map the Python side runs. The build directory is named by a hash of
every input (sources, generated text, compiler, flags); a finished build is moved into place atomically,
so concurrent first uses (pytest workers, several engineers' processes) never see half a library, and a
second use costs one stat. No toolchain is downloaded: a missing compiler is a ``CompilerMissing`` error
that says what to install.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from protocol.c_header import render_c_header
from protocol.c_tables import HEADER_NAME, SOURCE_NAME, render_header, render_source

SOURCES: Final = Path(__file__).parent / "firmware"
"""The C sources inside the package: in a checkout a link to the top-level ``firmware/``, in an installed
copy the files themselves (package data, pyproject.toml), so both compile the same way."""
FIRMWARE_ENV: Final = "PNEUMO_FIRMWARE_DIR"
"""Environment variable naming another firmware source tree (a lab's modified copy)."""
CACHE_ENV: Final = "PNEUMO_HIL_CACHE"
"""Environment variable naming the build cache directory (default: $XDG_CACHE_HOME/pneumo-hil)."""
WARNINGS: Final = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
SANITIZE_FLAGS: Final = (
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
    "-fno-omit-frame-pointer",
)
LIBRARY_NAME: Final = "libpneumo_fw.so"
HOST_TARGET: Final = "targets/host"
"""The host target's folder (its HAL and the ctypes glue), relative to the firmware tree."""
PROTOCOL_HEADER: Final = "pneumo_protocol.h"


class CompilerMissing(RuntimeError):
    """No C compiler to build the firmware with."""


class BuildFailed(RuntimeError):
    """The compiler refused the firmware sources (the message holds its diagnostics)."""


def firmware_dir() -> Path:
    """The C sources: $PNEUMO_FIRMWARE_DIR, else the package's own (:data:`SOURCES`)."""
    override = os.environ.get(FIRMWARE_ENV)
    root = Path(override) if override else SOURCES
    if not (root / "src").is_dir():
        raise BuildFailed(
            f"no firmware sources at {root} (set {FIRMWARE_ENV} to the firmware/ folder of a checkout)"
        )
    return root


def cache_root() -> Path:
    """Where builds are kept: $PNEUMO_HIL_CACHE, else $XDG_CACHE_HOME/pneumo-hil, else ~/.cache/pneumo-hil."""
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "pneumo-hil"


def find_compiler(name: str | None = None) -> str:
    """The compiler's path: ``name``, else $CC, else ``cc``. Raises CompilerMissing naming the fix."""
    wanted = name or os.environ.get("CC") or "cc"
    path = shutil.which(wanted)
    if path is None:
        raise CompilerMissing(
            f"the C firmware needs a C compiler, and `{wanted}` was not found on PATH; install one from "
            "the distribution (Debian: apt-get install gcc) or name it in $CC"
        )
    return path


def generated_files() -> dict[str, str]:
    """The generated header and tables, rendered from the protocol package now."""
    return {PROTOCOL_HEADER: render_c_header(), HEADER_NAME: render_header(), SOURCE_NAME: render_source()}


def source_files(root: Path, folders: Iterable[str] = ("include", "src")) -> dict[str, bytes]:
    """Relative path -> content of every .c/.h under the given folders of the firmware tree."""
    files: dict[str, bytes] = {}
    for folder in folders:
        base = root / folder
        for path in sorted(base.rglob("*")):
            if path.suffix in (".c", ".h") and path.is_file():
                files[path.relative_to(root).as_posix()] = path.read_bytes()
    return files


def _digest(parts: Iterable[bytes]) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "big"))
        h.update(part)
    return h.hexdigest()[:20]


def compiler_identity(compiler: str) -> bytes:
    """The compiler's version banner (part of the cache key: a new compiler rebuilds)."""
    result = subprocess.run([compiler, "--version"], capture_output=True, check=False)
    return compiler.encode() + result.stdout


@dataclass(frozen=True, slots=True)
class SourceTree:
    """A complete firmware source tree in one directory: firmware/include, firmware/src and the generated
    files, ready for any compiler (host, sanitized, AVR, ARM)."""

    root: Path
    generated: Path

    @property
    def include_dirs(self) -> tuple[Path, ...]:
        return (self.root / "include", self.generated)

    def sources(self, *extra: str) -> list[Path]:
        """Every portable .c file plus the generated tables, plus ``extra`` paths relative to root."""
        portable = sorted((self.root / "src").glob("*.c"))
        return [*portable, self.generated / SOURCE_NAME, *(self.root / e for e in extra)]


def write_generated(directory: Path, files: Mapping[str, str] | None = None) -> Path:
    """Write the generated files into ``directory``; returns it."""
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in (files or generated_files()).items():
        (directory / name).write_text(text, encoding="utf-8")
    return directory


def run_compiler(command: Sequence[str | Path]) -> None:
    """Run one compiler command; BuildFailed with its diagnostics if it fails."""
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise BuildFailed(f"{' '.join(str(c) for c in command)}\n{result.stderr}{result.stdout}")


def cached_build(
    kind: str, key_parts: Iterable[bytes], produce: Callable[[Path], None], artefact: str
) -> Path:
    """The artefact of a build identified by ``key_parts``: from the cache, or produced now into a fresh
    temporary directory by ``produce(directory)`` and then moved into place in one rename."""
    key = _digest([kind.encode(), *key_parts])
    final = cache_root() / kind / key
    if (final / artefact).is_file():
        return final / artefact
    final.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=final.parent))
    try:
        produce(work)
        if not (work / artefact).is_file():
            raise BuildFailed(f"the {kind} build produced no {artefact}")
        try:
            os.rename(work, final)
        except OSError:
            if not (final / artefact).is_file():  # not a concurrent winner: a real failure
                raise
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return final / artefact


def build_shared_library(sanitize: bool = False, compiler: str | None = None) -> Path:
    """The host shared library (``libpneumo_fw.so``) of the current sources, built if not cached, through
    the host target's Makefile (firmware/targets/host/Makefile: its flags are the only ones).

    ``sanitize`` adds AddressSanitizer and UndefinedBehaviorSanitizer (for a process that preloads the
    sanitizer runtime; the fuzz driver uses an executable instead).
    """
    cc = find_compiler(compiler)
    make = shutil.which("make")
    if make is None:
        raise CompilerMissing("the C firmware is built with `make`: install the Debian package make")
    root = firmware_dir()
    files = source_files(root, ("include", "src", HOST_TARGET, "app"))
    makefile = root / HOST_TARGET / "Makefile"
    generated = generated_files()
    extra = " ".join(SANITIZE_FLAGS if sanitize else ())
    key = [
        compiler_identity(cc),
        extra.encode(),
        makefile.read_bytes(),
        *(name.encode() + content for name, content in sorted(files.items())),
        *(name.encode() + text.encode() for name, text in sorted(generated.items())),
    ]

    def produce(directory: Path) -> None:
        gen = write_generated(directory / "generated", generated)  # present: make does not render them
        run_compiler([make, "-s", "-C", root / HOST_TARGET, f"OUT={directory}", f"GEN={gen}", f"CC={cc}",
                      f"EXTRA_CFLAGS={extra}"])  # fmt: skip

    return cached_build("host", key, produce, LIBRARY_NAME)


def build_id(library: Path | None = None) -> int:
    """FIRMWARE_BUILD of a host build: the first 32 bits of its cache key, the SHA-256 of every input
    (sources, generated tables, compiler and flags); of the current sources' build by default."""
    path = library if library is not None else build_shared_library()
    return int(path.parent.name[:8], 16)
