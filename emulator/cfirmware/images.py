"""Images of a target, built through the target's own Makefile (``firmware/targets/<target>/Makefile``).

The Makefile is the one place a target's flags and sources are written: what ``make -C
firmware/targets/avr`` builds for a lab to flash is what the emulator runs in simavr and what the budgets
measure. Here it runs with ``OUT`` (the image and one object folder per image, with the ``-fstack-usage``
files) and ``GEN`` (the headers and tables generated from the protocol package now) pointing into the build
cache, keyed by every input (sources, Makefile, generated text, compiler banner, make variables), so a
second use costs one stat.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from emulator.cfirmware.build import (
    BuildFailed,
    CompilerMissing,
    cached_build,
    compiler_identity,
    firmware_dir,
    generated_files,
    source_files,
    write_generated,
)

COMPILERS: Final = {"avr": ("avr-gcc", "gcc-avr"), "m0": ("arm-none-eabi-gcc", "gcc-arm-none-eabi")}
"""Target -> (its compiler, the Debian package that has it)."""
LAYOUT_SOURCE: Final = "tools/layout.c"
"""Offsets of the fields the emulator reads in a board's RAM, compiled for the target (never linked)."""


@dataclass(frozen=True, slots=True)
class ImageBuild:
    """One built image: its ELF and the folder of its objects (and their .su stack usage files)."""

    target: str
    image: str
    elf: Path

    @property
    def objects(self) -> Path:
        return self.elf.parent / self.image


def _make() -> str:
    path = shutil.which("make")
    if path is None:
        raise CompilerMissing("`make` not found: install the Debian package make")
    return path


def compiler(target: str) -> str:
    """The target's C compiler (CompilerMissing naming its Debian package)."""
    name, package = COMPILERS[target]
    path = shutil.which(name)
    if path is None:
        raise CompilerMissing(f"`{name}` not found: install the Debian package {package}")
    return path


def build_image(target: str, image: str, variables: Mapping[str, str] | None = None) -> ImageBuild:
    """``make -C firmware/targets/<target> OUT=... GEN=... <image>.elf`` (cached); ``variables`` are further
    make variables (``BRIDGE_BOARDS``)."""
    root = firmware_dir()
    folder = root / "targets" / target
    if not (folder / "Makefile").is_file():
        raise BuildFailed(f"no Makefile for target {target!r} in {folder}")
    cc = compiler(target)
    make = _make()
    files = source_files(root, ("include", "src", "app", "targets"))
    files[f"targets/{target}/Makefile"] = (folder / "Makefile").read_bytes()
    generated = generated_files()
    settings = sorted((variables or {}).items())
    key = [
        compiler_identity(cc),
        image.encode(),
        repr(settings).encode(),
        *(name.encode() + content for name, content in sorted(files.items())),
        *(name.encode() + text.encode() for name, text in sorted(generated.items())),
    ]

    def produce(directory: Path) -> None:
        gen = write_generated(directory / "generated", generated)  # present: make does not render them
        command = [
            make,
            "-s",
            "-C",
            str(folder),
            f"OUT={directory}",
            f"GEN={gen}",
            f"{directory}/{image}.elf",
        ]
        command += [f"{name}={value}" for name, value in settings]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise BuildFailed(f"{' '.join(command)}\n{result.stderr}{result.stdout}")

    elf = cached_build(f"image-{target}-{image}", key, produce, f"{image}.elf")
    return ImageBuild(target, image, elf)


_LAYOUT_SYMBOL = re.compile(r"^[0-9a-f]+ (?P<size>[0-9a-f]+) [bBdD] pn_layout_(?P<name>\w+)$")


def layout(target: str) -> dict[str, int]:
    """Field name -> offset in the image's RAM object, as the target's compiler lays out the structs
    (``firmware/tools/layout.c``: each offset is the size of an array, read back with nm)."""
    root = firmware_dir()
    cc = compiler(target)
    nm = cc.replace("gcc", "nm")
    generated = generated_files()
    source = root / LAYOUT_SOURCE
    files = source_files(root, ("include",))
    key = [
        compiler_identity(cc),
        source.read_bytes(),
        *(name.encode() + content for name, content in sorted(files.items())),
        *(name.encode() + text.encode() for name, text in sorted(generated.items())),
    ]
    mcu = ["-mmcu=atmega328p"] if target == "avr" else ["-mcpu=cortex-m0plus", "-mthumb"]

    def produce(directory: Path) -> None:
        gen = write_generated(directory / "generated", generated)
        output = str(directory / "layout.o")
        command = [cc, *mcu, "-std=c99", "-fno-common", "-c", str(source), "-o", output,
                   f"-I{root / 'include'}", f"-I{gen}"]  # fmt: skip
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise BuildFailed(f"{' '.join(command)}\n{result.stderr}")

    obj = cached_build(f"layout-{target}", key, produce, "layout.o")
    listing = subprocess.run([nm, "-S", str(obj)], capture_output=True, text=True, check=True).stdout
    offsets = {}
    for line in listing.splitlines():
        match = _LAYOUT_SYMBOL.match(line)
        if match is not None:
            offsets[match["name"]] = int(match["size"], 16) - 1
    return offsets
