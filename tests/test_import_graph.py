"""The import graph of protocol/, emulator/ and bench/, read from the source: every import is an arrow,
those made inside a function (to keep a command's start-up fast) and under ``TYPE_CHECKING`` too, since a
reader and a tool follow them all. The rooms (a package, or a top-level module such as ``bench/records.py``)
form no circle, and no arrow runs back up the floors docs/architecture.md draws: protocol at the bottom,
the emulator (board side) and the bench (host side) on it, the bench reaching the emulator only through
its launcher's public entry points, the report handed what it reports (never importing the experiments)."""

from __future__ import annotations

import ast
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "emulator", "bench")

LAUNCHER_REACHES = {"emulator", "emulator.cli", "emulator.config"}
"""What ``bench/launcher.py`` may import of the emulator: its public entry points, to start it."""
FIT_REACHES = {"emulator", "emulator.replay"}
"""What the plant fit (``bench/fit``, its command) may import of the emulator: the public API and the replay
API it evaluates candidate plants on (docs/architecture.md)."""


def emulator_reaches(source: str) -> set[str]:
    """The emulator modules a bench module may import."""
    if source == "bench.launcher":
        return LAUNCHER_REACHES
    if source == "bench.cli.fit_cmd" or source.startswith("bench.fit"):
        return FIT_REACHES
    return set()


@dataclass(frozen=True)
class Arrow:
    source: str
    target: str
    line: int
    local: bool
    """Made inside a function."""


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            if "cfirmware/firmware" in path.as_posix():  # the C sources' folder (a link to firmware/)
                continue
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


MODULES = _modules()


def _owner(name: str) -> str | None:
    """The project module an imported name lives in (``a.b.c`` -> ``a.b`` when ``c`` is an attribute)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path) -> Iterator[Arrow]:
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    stack: list[tuple[ast.AST, bool]] = [(tree, False)]
    while stack:
        node, local = stack.pop()
        inner = local or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        stack += [(child, inner) for child in ast.iter_child_nodes(node)]
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for name in names:
            target = _owner(name)
            if target is not None and target != module:
                yield Arrow(module, target, node.lineno, local)


ARROWS = [arrow for module, path in MODULES.items() for arrow in _imports(module, path)]


def room(module: str) -> str:
    """A package, or a module directly under a top-level package (``bench.records``) as a room of its own."""
    if MODULES[module].name == "__init__.py" or module.count(".") <= 1:
        return module
    return module.rpartition(".")[0]


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one room (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    circles = []
    for start in list(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = len(index)
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(graph[succ]))))
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        circles.append(sorted(component))
    return circles


def test_the_graph_is_read_whole() -> None:
    # the reader sees the function-local imports the command line uses to start fast (about 230 today)
    assert len(MODULES) > 250 and sum(a.local for a in ARROWS) > 100
    local = {(a.source, a.target) for a in ARROWS if a.local}
    assert ("emulator.app", "emulator.assembly") in local  # build_bridge_for imports it when called


def test_no_circle_between_rooms() -> None:
    graph: dict[str, set[str]] = defaultdict(set)
    for arrow in ARROWS:
        source, target = room(arrow.source), room(arrow.target)
        graph.setdefault(target, set())
        if source != target:
            graph[source].add(target)
    circles = _circles(graph)
    explained = [
        [f"{a.source}:{a.line} -> {a.target}" + (" (in a function)" if a.local else "") for a in ARROWS
         if room(a.source) in c and room(a.target) in c and room(a.source) != room(a.target)]
        for c in circles
    ]  # fmt: skip
    assert circles == [], explained


@pytest.mark.parametrize(
    ("low", "high"),
    [("protocol", "emulator"), ("protocol", "bench"), ("emulator", "bench")],
)
def test_no_arrow_runs_back_up(low: str, high: str) -> None:
    back = [f"{a.source}:{a.line} -> {a.target}" for a in ARROWS if a.source.split(".")[0] == low
            and a.target.split(".")[0] == high]  # fmt: skip
    assert back == []


def test_the_bench_reaches_the_emulator_only_through_the_launcher_and_the_fit() -> None:
    reached = {
        (a.source, a.target)
        for a in ARROWS
        if a.source.startswith("bench") and a.target.startswith("emulator")
    }
    assert [(source, target) for source, target in reached if target not in emulator_reaches(source)] == []


def test_the_report_never_imports_the_experiments() -> None:
    wrong = [
        f"{a.source}:{a.line} -> {a.target}"
        for a in ARROWS
        if room(a.source).startswith("bench.report") and a.target.startswith("bench.experiments")
    ]
    assert wrong == []
