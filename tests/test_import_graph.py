"""The import graph of protocol/, emulator/ and bench/, read from the source: every import is an arrow,
those made inside a function (to keep a command's start-up fast) and under ``TYPE_CHECKING`` too, since a
reader and a tool follow them all. The rooms (a package, or a top-level module such as ``bench/records.py``)
form no circle, and no arrow runs back up the floors docs/architecture.md draws: protocol at the bottom,
the emulator (board side) and the bench (host side) on it, the bench reaching the emulator only through
its launcher's public entry points, the report handed what it reports (never importing the experiments)."""

from __future__ import annotations

import ast
import re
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
    project: bool = True
    """The target is a module of protocol/, emulator/ or bench/ (else a module of Python or a dependency,
    named as the statement names it: ``from scipy.stats import norm`` -> ``scipy.stats``)."""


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
            names = [(alias.name, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [(f"{base}.{alias.name}", base) for alias in node.names]
        else:
            continue
        for name, outside in names:
            target = _owner(name)
            if target is None:
                yield Arrow(module, outside, node.lineno, local, project=False)
            elif target != module:
                yield Arrow(module, target, node.lineno, local)


EVERY_IMPORT = [arrow for module, path in MODULES.items() for arrow in _imports(module, path)]
ARROWS = [arrow for arrow in EVERY_IMPORT if arrow.project]
"""The arrows between the project's own modules."""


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
    # the reader sees the function-local imports the command line uses to start fast (about 200 today)
    assert len(MODULES) > 250 and sum(a.local for a in ARROWS) > 100
    local = {(a.source, a.target) for a in ARROWS if a.local}
    assert ("bench.cli.campaign_cmd", "bench.campaign.runner") in local  # only `campaign run` needs it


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


LIMIT_MS = 50
"""A function-local import saves its module's import cost until the function runs; below this, the import
belongs at the top of its module, where a reader and a tool see it."""

LOCAL_IMPORTS: dict[str, dict[str, str]] = {
    "bench.cli.bridge_cmd": {
        "asyncio": "start-up: +29 ms, 52 modules, pneumo-bench --help",
        "bench.mqtt.bridge": "159 ms",
        "bench.mqtt.commands": "98 ms",
        "bench.mqtt.settings": "97 ms",
        "bench.mqtt.topics": "90 ms",
    },
    "bench.cli.calibrate_cmd": {
        "bench.calibration.deadzone": "132 ms",
        "bench.calibration.knee": "138 ms",
        "bench.calibration.speed": "141 ms",
        "bench.workflows.calibration": "1264 ms",
    },
    "bench.cli.campaign_cmd": {
        "asyncio": "start-up: +29 ms, 52 modules, pneumo-bench --help",
        "bench.campaign.kinds_reference": "start-up: +28 ms, 17 modules, pneumo-bench --help",
        "bench.campaign.layout": "71 ms",
        "bench.campaign.loader": "177 ms",
        "bench.campaign.plants": "start-up: +38 ms, 30 modules, pneumo-bench --help",
        "bench.campaign.runner": "1892 ms",
        "bench.campaigns": "start-up: +6 ms, 9 modules, pneumo-bench --help",
        "bench.dashboard.server": "418 ms",
        "bench.mqtt": "97 ms",
        "bench.recording": "start-up: +23 ms, 7 modules, pneumo-bench --help",
        "bench.report.build": "1652 ms",
        "bench.report.console": "1606 ms",
    },
    "bench.cli.common": {
        "asyncio": "start-up: +30 ms, 52 modules, pneumo-bench --help",
        "bench.client.observing": "96 ms",
        "bench.client.ownership": "97 ms",
        "bench.workflows.session": "97 ms",
    },
    "bench.cli.dashboard_cmd": {
        "asyncio": "start-up: +32 ms, 52 modules, pneumo-bench --help",
        "bench.client": "88 ms",
        "bench.dashboard.app": "352 ms",
        "bench.dashboard.commands": "152 ms",
        "bench.dashboard.embedded": "317 ms",
        "bench.dashboard.hub": "240 ms",
        "bench.dashboard.link": "120 ms",
        "bench.dashboard.mqtt_source": "237 ms",
        "bench.dashboard.security": "start-up: +14 ms, 8 modules, pneumo-bench --help",
        "bench.dashboard.server": "432 ms",
        "bench.mqtt.bridge": "201 ms",
        "bench.mqtt.settings": "96 ms",
        "bench.mqtt.topics": "104 ms",
        "bench.workflows.session": "92 ms",
    },
    "bench.cli.design_cmd": {
        "bench.design.design": "136 ms",
        "bench.design.horizon": "134 ms",
        "bench.design.laws": "start-up: +1 ms, 2 modules, pneumo-bench --help",
        "bench.design.registers": "136 ms",
        "bench.workflows.design": "1938 ms",
    },
    "bench.cli.export_cmd": {
        "bench.store": "start-up: +75 ms, 30 modules, pneumo-bench --help",
    },
    "bench.cli.fit_cmd": {
        "bench.campaign.loader": "198 ms",
        "bench.fit.optimise": "1321 ms",
        "bench.fit.recorded": "2447 ms",
        "bench.fit.space": "start-up: +34 ms, 22 modules, pneumo-bench --help",
        "bench.fit.workflow": "1189 ms",
        "emulator": "start-up: +53 ms, 20 modules, pneumo-bench --help",
        "tomllib": "start-up: +6 ms, 8 modules, pneumo-bench --help",
    },
    "bench.cli.get_cmd": {
        "bench.client.convert": "140 ms",
        "bench.mqtt.observe": "133 ms",
        "bench.mqtt.settings": "109 ms",
        "bench.mqtt.topics": "107 ms",
        "difflib": "start-up: +2 ms, 3 modules, pneumo-bench --help",
    },
    "bench.cli.identify_cmd": {
        "bench.identify.options": "start-up: +1 ms, 2 modules, pneumo-bench --help",
        "bench.workflows.identification": "2332 ms",
        "bench.workflows.identify_settings": "102 ms",
    },
    "bench.cli.monitor_cmd": {
        "asyncio": "start-up: +28 ms, 52 modules, pneumo-bench --help",
        "bench.client.observing": "90 ms",
        "bench.mqtt.observe": "118 ms",
        "bench.mqtt.settings": "113 ms",
        "bench.mqtt.topics": "97 ms",
        "bench.records": "start-up: +16 ms, 2 modules, pneumo-bench --help",
    },
    "bench.cli.ports_cmd": {
        "bench.transport.ports": "start-up: +36 ms, 66 modules, pneumo-bench --help",
    },
    "bench.cli.set_cmd": {
        "asyncio": "start-up: +25 ms, 52 modules, pneumo-bench --help",
        "bench.client.convert": "96 ms",
    },
    "bench.cli.sweep_cmd": {
        "bench.campaigns.sweeps": "start-up: +10 ms, 10 modules, pneumo-bench --help",
        "bench.sweep.errors": "start-up: +13 ms, 14 modules, pneumo-bench --help",
        "bench.sweep.executors": "390 ms",
        "bench.sweep.layout": "273 ms",
        "bench.sweep.report": "386 ms",
        "bench.sweep.runner": "434 ms",
        "bench.sweep.spec": "277 ms",
    },
    "bench.client.identity": {
        "protocol.version": "start-up: +0 ms, 1 module, pneumo-bench identify --no-such-option",
    },
    "bench.dashboard.campaign": {
        "bench.report.analysis": "2107 ms",
        "bench.report.runs": "212 ms",
    },
    "bench.entry": {
        "bench.cli": "107 ms",
    },
    "bench.fit.sensitivity": {
        "scipy.stats": "1420 ms",
    },
    "bench.fit.tasks": {
        "bench.fit.optimise": "1609 ms",
        "bench.fit.paper": "2776 ms",
        "bench.fit.recorded": "2576 ms",
        "emulator.replay": "128 ms",
    },
    "bench.launcher": {
        "asyncio": "start-up: +36 ms, 52 modules, pneumo-bench --help",
        "ctypes": "start-up: +3 ms, 3 modules, pneumo-bench --help",
        "emulator": "start-up: +40 ms, 20 modules, pneumo-bench --help",
        "emulator.cli": "start-up: +32 ms, 21 modules, pneumo-bench --help",
        "emulator.config": "227 ms",
    },
    "bench.report.kinds": {
        "bench.report.analysis": "1593 ms",
        "bench.report.figures": "1632 ms",
        "bench.report.metrics": "134 ms",
        "bench.report.sweeps": "1569 ms",
        "bench.report.tables": "1615 ms",
        "numpy": "119 ms",
    },
    "bench.sweep.catalog": {
        "bench.report.analysis": "1475 ms",
    },
    "bench.sweep.executors": {
        "distributed": "285 ms",
    },
    "bench.sweep.report": {
        "bench.sweep.figures": "379 ms",
    },
    "bench.sweep.runner": {
        "bench.sweep.store": "extra: pyarrow (sweep), which `sweep run` checks for after importing this",
    },
    "bench.sweep.sampling": {
        "scipy.stats": "802 ms",
    },
    "bench.sweep.store": {
        "pyarrow.dataset": "58 ms",
    },
    "bench.sweep.tasks": {
        "bench.campaign.runner": "1734 ms",
        "bench.report.analysis": "1422 ms",
    },
    "bench.transport.error_mapping": {
        "bench.transport.ports": "start-up: +3 ms, 1 module, pneumo-bench identify --no-such-option",
    },
    "bench.workflows.identify_settings": {
        "bench.workflows.loaders": "79 ms",
    },
    "emulator": {
        "emulator.assembly": "92 ms",
        "emulator.cfirmware.avr": "69 ms",
        "emulator.cfirmware.build": "52 ms",
        "emulator.cplant": "start-up: +1 ms, 1 module, pneumo-bench info",
        "emulator.plant.presets": "start-up: +0 ms, 1 module, pneumo-bench info",
        "emulator.plant.ranges": "start-up: +2 ms, 1 module, pneumo-bench info",
    },
    "emulator.assembly": {
        "emulator.cfirmware.avr": "start-up: +9 ms, 6 modules, the emulator of info",
        "emulator.cfirmware.board": "start-up: +9 ms, 5 modules, the emulator of info",
        "emulator.cfirmware.bridge": "start-up: +11 ms, 6 modules, the emulator of info",
    },
    "emulator.cli": {
        "emulator.app": "156 ms",
        "emulator.assembly": "85 ms",
        "emulator.cfirmware.build": "start-up: +49 ms, 29 modules, pneumo-emulator --help",
        "emulator.config": "142 ms",
        "emulator.endpoints": "80 ms",
        "emulator.logs": "start-up: +10 ms, 16 modules, pneumo-emulator --help",
        "logging": "start-up: +3 ms, 2 modules, pneumo-emulator --help",
        "protocol.registers": "start-up: +9 ms, 4 modules, pneumo-emulator --help",
    },
    "emulator.cplant": {
        "emulator.cplant.plant": "64 ms",
    },
    "emulator.plant.factory": {
        "emulator.plant.linear": "start-up: +1 ms, 1 module, pneumo-bench info",
        "emulator.plant.physical": "start-up: +11 ms, 3 modules, pneumo-bench info",
    },
    "protocol.meta": {
        "importlib.metadata": "start-up: +15 ms, 35 modules, pneumo-bench --help",
    },
}
"""Every function-local import left, by importer and imported module, and why it is local: ``"N ms"``, the
imported module's cost beyond what the importer's own imports load (over LIMIT_MS); ``"start-up: ..."``,
what moving it to the top would add to a start-up of the command line (``pneumo-bench --help``, a command's
refused bad option, ``info``, the emulator ``info`` starts, ``pneumo-emulator --help``); ``"extra: ..."``,
an optional extra the module must import without; ``"circle: A -> B -> A"``, the module-level import
circle it would close. The figures are scripts/local_import_costs.py's (median of 3 fresh processes, 9
near the limit, on the shared 2-vCPU development machine: they move by 10-20 %; ``--dict`` prints these
entries); the test reads the source only and measures nothing."""

LISTED = {(importer, target) for importer, targets in LOCAL_IMPORTS.items() for target in targets}

REASON = re.compile(r"(?P<ms>\d+) ms|start-up: \+\d+ ms, \d+ modules?, .+|extra: .+|circle: \S+( -> \S+)+")


def unlisted(arrows: list[Arrow]) -> list[str]:
    """The function-local imports of ``arrows`` the allowlist does not explain."""
    return sorted(
        {f"{a.source} -> {a.target}" for a in arrows if a.local and (a.source, a.target) not in LISTED}
    )


def test_every_function_local_import_is_listed_with_why_it_is_local() -> None:
    assert unlisted(EVERY_IMPORT) == []


def test_the_allowlist_has_no_stale_entry() -> None:
    local = {(a.source, a.target) for a in EVERY_IMPORT if a.local}
    assert sorted(LISTED - local) == []


def test_each_reason_keeps_an_import_local() -> None:
    wrong = []
    for importer, targets in LOCAL_IMPORTS.items():
        for target, why in targets.items():
            found = REASON.fullmatch(why)
            if found is None or (found["ms"] is not None and int(found["ms"]) <= LIMIT_MS):
                wrong.append((importer, target, why))
    assert wrong == []


def test_a_new_local_import_is_caught(tmp_path: Path) -> None:
    scratch = tmp_path / "scratch.py"
    scratch.write_text("def later() -> None:\n    import difflib\n    from bench.errors import UsageError\n")
    found = unlisted(list(_imports("bench.scratch", scratch)))
    assert found == ["bench.scratch -> bench.errors", "bench.scratch -> difflib"]
