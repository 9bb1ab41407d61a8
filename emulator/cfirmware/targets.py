"""Microcontroller images of the C firmware and their measurements: flash, static RAM, worst stack, cycles.

Two stand-ins for the paper's CY8C27443 (no compiler for its M8C core is to be had): an ATmega328P at
16 MHz (``avr-gcc``, ``avr-libc``; cycles counted in ``simavr`` through ``libsimavr``) and a Cortex-M0+, an
STM32G031 (``arm-none-eabi-gcc``; size only). Every image is built through its target's Makefile
(:mod:`emulator.cfirmware.images`): the flashable ``actuator`` and ``bridge`` and the two measurement
images, ``tick`` (a full gain-bank write handled, then the tick in every closed-loop mode, each timed) and
``codec`` (a full frame in, a full reply out).

Worst stack is computed statically: the per-function frames of ``-fstack-usage`` along the deepest path of
the call graph read from the disassembly (calls and tail jumps to other functions), plus the return address
each call pushes on the AVR, plus the deepest interrupt handler (interrupts do not nest on either target)
with what the hardware pushes on entry; a recursive or indirect call makes the bound unknown and is
refused. The AVR run in simavr also paints the free SRAM and reports how much of it the stack really
touched, which the static bound must cover.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from emulator.cfirmware import images
from emulator.cfirmware.build import (
    WARNINGS,
    BuildFailed,
    CompilerMissing,
    cached_build,
    compiler_identity,
    firmware_dir,
    run_compiler,
)

AVR_FLASH_LIMIT: Final = 32 * 1024
AVR_RAM_LIMIT: Final = 2 * 1024
"""Static RAM plus worst stack must fit the ATmega328P's 2 KB of SRAM."""
AVR_CALL_BYTES: Final = 2
"""A call on a 32 KB AVR pushes a 2-byte return address that -fstack-usage does not count."""
AVR_BUDGET_FLASH: Final = 16 * 1024
AVR_BUDGET_RAM: Final = 1024
"""The actuator's budget: the paper's CY8C27443 has 16 KB of flash; 1 KB of RAM, worst stack included."""
M0_FLASH_LIMIT: Final = 62 * 1024
M0_RAM_LIMIT: Final = 8 * 1024
"""The STM32G031K8's flash (less the non-volatile page) and SRAM."""
UNKNOWN_LIBRARY_FRAME: Final = 16
"""Stack charged to a library routine without -fstack-usage data (libgcc arithmetic helpers push a few
registers at most); the simavr measurement checks the bound."""
BENCH_PROGRAM: Final = "codec"
"""The codec measurement image (targets/bench_main.c): a full frame decoded, a full reply built."""
TICK_PROGRAM: Final = "tick"
"""The actuator measurement image of the budgets (targets/tick_main.c): a full frame handled and the tick
in every closed-loop mode."""
ACTUATOR: Final = "actuator"
BRIDGE: Final = "bridge"
"""The flashable images (targets/<target>/actuator_main.c, bridge_main.c)."""
INTERRUPT_ENTRY_BYTES: Final = {"avr": 2, "m0": 32 + 4}
"""What the hardware pushes when an interrupt is taken: the AVR its 2-byte return address, a Cortex-M0+ its
8-word exception frame and up to 4 bytes of alignment."""
_HANDLER: Final = {"avr": re.compile(r"^__vector_\d+$"), "m0": re.compile(r"^\w+_(IRQ)?Handler$")}
SIMAVR_HARNESS: Final = "tools/simavr_cycles.c"


@dataclass(frozen=True, slots=True)
class StackBound:
    """Deepest call path from the entry and its stack in bytes (the deepest interrupt included)."""

    bytes: int
    path: tuple[str, ...]
    unknown: tuple[str, ...] = ()
    """Functions on the graph without -fstack-usage data (charged UNKNOWN_LIBRARY_FRAME each)."""
    interrupt: tuple[str, ...] = ()
    """The deepest interrupt handler's path (its bytes and the hardware's entry frame are in ``bytes``)."""


@dataclass(frozen=True, slots=True)
class TargetImage:
    """One linked image and what it costs."""

    target: str
    elf: Path
    flash_bytes: int
    static_ram_bytes: int
    stack: StackBound
    symbols: Mapping[str, int] = field(default_factory=dict)

    @property
    def ram_bytes(self) -> int:
        """Static RAM plus the worst stack."""
        return self.static_ram_bytes + self.stack.bytes


@dataclass(frozen=True, slots=True)
class SimavrRun:
    """What the simavr harness saw: cycles per marked section, reported values, stack touched."""

    sections: Mapping[int, int]
    """Cycles of the last run of each section."""
    worst: Mapping[int, int]
    """Cycles of the longest run of each section."""
    values: tuple[int, ...]
    stack_bytes: int
    total_cycles: int
    state: str


def tool(name: str, package: str) -> str:
    """The path of a cross tool, or CompilerMissing naming the Debian package to install."""
    path = shutil.which(name)
    if path is None:
        raise CompilerMissing(f"`{name}` not found: install the Debian package {package}")
    return path


_SU_LINE = re.compile(r"^(?P<where>[^\t]*):(?P<function>[^:\t]+)\t(?P<bytes>\d+)\t(?P<kind>\S+)")


def parse_stack_usage(texts: Sequence[str]) -> dict[str, int]:
    """Function -> frame bytes from -fstack-usage files (the larger frame if a static name repeats).

    Refuses frames that are not static or bounded (a VLA or alloca has no bound)."""
    frames: dict[str, int] = {}
    for text in texts:
        for line in text.splitlines():
            match = _SU_LINE.match(line)
            if match is None:
                continue
            if "dynamic" in match["kind"] and "bounded" not in match["kind"]:
                raise BuildFailed(f"unbounded stack frame: {line}")
            name = match["function"]
            frames[name] = max(frames.get(name, 0), int(match["bytes"]))
    return frames


_CLONE = re.compile(r"\.(constprop|isra|part|cold|lto_priv)\.\d+$")


def frame_of(frames: Mapping[str, int], symbol: str) -> int | None:
    """The -fstack-usage frame of a symbol, also for gcc's clones (f.constprop.0, f.isra.0, f.part.0),
    which the .su files list under the source name."""
    base = symbol
    while True:
        if base in frames:
            return frames[base]
        numbered = re.sub(r"\.\d+$", "", base)  # gcc lists f.constprop.0 as f.constprop
        if numbered != base and numbered in frames:
            return frames[numbered]
        match = _CLONE.search(base)
        if match is None:
            return None
        base = base[: match.start()]


_FUNCTION = re.compile(r"^[0-9a-f]+ <(?P<name>[^>]+)>:$")
_BRANCH = re.compile(r"\t(?P<op>call|rcall|jmp|rjmp|bl|blx|b|b\.n|b\.w)\s+[^<]*<(?P<target>[^>+]+)>")
# Calls through a register. Indirect jumps are not: switch tables (AVR ijmp) and returns through a popped
# register (Thumb-1 "pop {r3}; bx r3") jump within the call graph already walked.
_INDIRECT = re.compile(r"\t(?P<op>icall|eicall|blx\s+r\d+)\b")


def parse_call_graph(disassembly: str) -> tuple[dict[str, set[str]], set[str]]:
    """Function -> functions it calls or tail-jumps to, and the functions with an indirect call."""
    graph: dict[str, set[str]] = {}
    indirect: set[str] = set()
    current: str | None = None
    for line in disassembly.splitlines():
        head = _FUNCTION.match(line)
        if head is not None:
            current = head["name"]
            graph.setdefault(current, set())
            continue
        if current is None:
            continue
        branch = _BRANCH.search(line)
        if branch is not None and branch["target"] != current:
            graph[current].add(branch["target"])
        elif _INDIRECT.search(line):
            indirect.add(current)
    return graph, indirect


def worst_stack(
    graph: Mapping[str, set[str]],
    frames: Mapping[str, int],
    entry: str,
    call_bytes: int,
    indirect: set[str] | None = None,
) -> StackBound:
    """The deepest stack from ``entry``: frame sizes summed along the worst path, ``call_bytes`` per call.

    Raises BuildFailed for recursion or an indirect call on a reachable path (no static bound)."""
    indirect = indirect or set()
    unknown: set[str] = set()
    memo: dict[str, tuple[int, tuple[str, ...]]] = {}

    def visit(name: str, stack: tuple[str, ...]) -> tuple[int, tuple[str, ...]]:
        if name in stack:
            raise BuildFailed(f"recursion through {' -> '.join((*stack, name))}: no static stack bound")
        if name in indirect:
            raise BuildFailed(f"{name} calls through a pointer: no static stack bound")
        if name in memo:
            return memo[name]
        frame = frame_of(frames, name)
        if frame is None:
            unknown.add(name)
            frame = UNKNOWN_LIBRARY_FRAME
        best: tuple[int, tuple[str, ...]] = (0, ())
        for callee in sorted(graph.get(name, ())):
            depth, path = visit(callee, (*stack, name))
            if depth + call_bytes > best[0]:
                best = (depth + call_bytes, path)
        memo[name] = (frame + best[0], (name, *best[1]))
        return memo[name]

    total, path = visit(entry, ())
    return StackBound(total, path, tuple(sorted(unknown)))


def _section_sizes(size_tool: str, elf: Path) -> dict[str, int]:
    result = subprocess.run([size_tool, "-A", str(elf)], capture_output=True, text=True, check=True)
    sizes: dict[str, int] = {}
    for line in result.stdout.splitlines()[2:]:
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def _symbols(nm_tool: str, elf: Path) -> dict[str, int]:
    result = subprocess.run([nm_tool, str(elf)], capture_output=True, text=True, check=True)
    symbols = {}
    for line in result.stdout.splitlines():
        parts = line.split()
        if len(parts) == 3:
            symbols[parts[2]] = int(parts[0], 16)
    return symbols


_TOOLS: Final = {"avr": ("avr-", "binutils-avr"), "m0": ("arm-none-eabi-", "binutils-arm-none-eabi")}
_CALL_BYTES: Final = {"avr": AVR_CALL_BYTES, "m0": 0}
_ENTRY: Final = {"avr": "main", "m0": "pn_reset_handler"}


def build_image(target: str, program: str = BENCH_PROGRAM, bridge_boards: int | None = None) -> TargetImage:
    """Build one image of ``target`` ("avr" or "m0") through its Makefile and measure it: ``program`` is
    BENCH_PROGRAM, TICK_PROGRAM, ACTUATOR or BRIDGE; ``bridge_boards`` sizes a bridge (BRIDGE_BOARDS)."""
    prefix, package = _TOOLS[target]
    size_tool, nm_tool, objdump = (tool(prefix + name, package) for name in ("size", "nm", "objdump"))
    variables = {"BRIDGE_BOARDS": str(bridge_boards)} if bridge_boards is not None else None
    built = images.build_image(target, program, variables)
    elf = built.elf
    sizes = _section_sizes(size_tool, elf)
    flash = sum(sizes.get(name, 0) for name in (".text", ".data", ".rodata", ".vectors", ".ARM.exidx"))
    ram = sum(sizes.get(name, 0) for name in (".data", ".bss", ".noinit"))
    frames = parse_stack_usage([p.read_text() for p in sorted(built.objects.glob("*.su"))])
    dump = subprocess.run([objdump, "-d", str(elf)], capture_output=True, text=True, check=True).stdout
    graph, indirect = parse_call_graph(dump)
    stack = worst_stack(graph, frames, _ENTRY[target], _CALL_BYTES[target], indirect)
    handlers = sorted(name for name in graph if _HANDLER[target].match(name))
    deepest: StackBound | None = None
    for handler in handlers:
        bound = worst_stack(graph, frames, handler, _CALL_BYTES[target], indirect)
        if deepest is None or bound.bytes > deepest.bytes:
            deepest = bound
    if deepest is not None:
        stack = StackBound(stack.bytes + deepest.bytes + INTERRUPT_ENTRY_BYTES[target], stack.path,
                           tuple(sorted({*stack.unknown, *deepest.unknown})), deepest.path)  # fmt: skip
    return TargetImage(target, elf, flash, ram, stack, _symbols(nm_tool, elf))


def simavr_harness() -> Path:
    """The simavr harness executable (built with the host cc against libsimavr, cached)."""
    cc = tool("cc", "gcc")
    root = firmware_dir()
    source = root / SIMAVR_HARNESS
    include = Path("/usr/include/simavr")
    if not (include / "sim_avr.h").is_file():
        raise CompilerMissing("simavr headers not found: install the Debian package libsimavr-dev")
    key = [compiler_identity(cc), source.read_bytes()]

    def produce(directory: Path) -> None:
        run_compiler(
            [cc, *WARNINGS, "-O2", "-isystem", include, source, "-lsimavr", "-o", directory / "simavr_cycles"]
        )

    return cached_build("simavr", key, produce, "simavr_cycles")


def run_simavr(image: TargetImage, max_cycles: int = 100_000_000) -> SimavrRun:
    """Run an AVR image in simavr to its halt; the cycles of each marked section."""
    if image.target != "avr":
        raise ValueError(f"simavr runs AVR images, not {image.target}")
    bss_end = image.symbols.get("__bss_end", image.symbols.get("_end"))
    if bss_end is None:
        raise BuildFailed(f"{image.elf} has no __bss_end symbol")
    result = subprocess.run(
        [str(simavr_harness()), str(image.elf), f"{bss_end & 0xFFFF:x}", str(max_cycles)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    sections: dict[int, int] = {}
    worst: dict[int, int] = {}
    values: list[int] = []
    stack = total = 0
    state = "?"
    for line in result.stdout.splitlines():
        parts = line.split()
        if parts[:1] == ["section"]:
            sections[int(parts[1])] = int(parts[2])
            worst[int(parts[1])] = max(worst.get(int(parts[1]), 0), int(parts[2]))
        elif parts[:1] == ["value"]:
            values.append(int(parts[1]))
        elif parts[:1] == ["stack"]:
            stack = int(parts[1])
        elif parts[:1] == ["cycles"]:
            total = int(parts[1])
        elif parts[:1] == ["state"]:
            state = parts[1]
    if state != "done":
        raise BuildFailed(f"simavr run of {image.elf} ended {state}:\n{result.stdout}{result.stderr}")
    return SimavrRun(sections, worst, tuple(values), stack, total, state)
