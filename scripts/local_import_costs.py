"""What each function-local import in protocol/, emulator/ and bench/ saves: the table behind the allowlist
``LOCAL_IMPORTS`` of tests/test_import_graph.py.

An import made inside a function is paid when the function first runs instead of when its module is
imported. What that saves is the target's cost *beyond what the importing module already loads*: each
figure is measured in a fresh interpreter that first imports the importer (its own top-level imports with
it), then times the local import statement (``time.perf_counter`` around it; median of ``--repeats`` fresh
processes; 0 when it loads no new module).

A second figure says what the import would add to the command line's start-up if it moved to the top of its
module. The start-up paths: ``pneumo-bench --help``, ``--version``, ``COMMAND --no-such-option`` for every
command (a refused bad option: that command's parser is built, nothing runs), ``pneumo-bench info`` (the
bench side; it starts and stops an emulator), the emulator that ``info`` starts (``python -m emulator --pty
...``, its modules read from ``-X importtime``) and ``pneumo-emulator --help``. When the importer is loaded on
a path and the target would load modules that path does not load, the import is timed again after
importing every module that path loads.

The imports are found by the test's own reader (one owner for which imports are local). Verdicts: ``cost``
(over ``--limit`` ms beyond the importer: stays local), ``start-up`` (moving it would load more on a start-up
path: stays local), else ``move``. Circles are not measured here: the test's graph and a fresh import of
every module say whether a moved import closes one.

Run from the repository root, on a quiet machine if you can (the figures move by 10-20 % on a shared one):
``nice -n 10 python3 scripts/local_import_costs.py [--repeats 3]`` prints the table (a few minutes: one
process per import and repeat). ``--dict`` adds the allowlist entries in the test's format; ``--match 'A ->
B'`` measures only the imports whose "importer -> target" contains the text (again, with more
``--repeats``, for one near the limit); ``--loaded FILE`` only writes the modules each start-up path loads
(JSON), to compare two trees (``--root``).
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import json
import os
import signal
import statistics
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
LIMIT_MS = 50.0

SETUP_IMPORTER = "import importlib\nimportlib.import_module({importer!r})\n"
SETUP_COMMAND = (
    "import contextlib, io\n"
    "from {program}.cli import main\n"
    "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
    "    try:\n"
    "        main({argv!r})\n"
    "    except SystemExit:\n"
    "        pass\n"
)
SETUP_LOADED = (
    "import contextlib, importlib\n"
    "for name in {modules!r}:\n"
    "    with contextlib.suppress(Exception):\n"
    "        importlib.import_module(name)\n"
)
TIMED = (
    "import json, sys, time\n"
    "before = set(sys.modules)\n"
    "started = time.perf_counter()\n"
    "exec({statement!r}, {{}})\n"
    "elapsed = time.perf_counter() - started\n"
    "print(json.dumps([elapsed, sorted(set(sys.modules) - before)]))\n"
)
LOADED = "import json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
EMULATOR_ARGV = ["-m", "emulator", "--pty", "--json", "--plant", "nonlinear", "--boards", "1", "--seed", "0"]
"""The emulator as ``pneumo-bench info`` starts it (bench.launcher.emulator_argv, at full speed)."""


def _graph_test(root: Path) -> ModuleType:
    """tests/test_import_graph.py, loaded by path (tests/ is no package)."""
    path = root / "tests" / "test_import_graph.py"
    spec = importlib.util.spec_from_file_location("test_import_graph", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@dataclass
class Row:
    importer: str
    target: str
    lines: list[int]
    statement: str
    cost_ms: float = 0.0
    new_modules: list[str] = field(default_factory=list)
    path: str = ""
    """The first start-up path that loads the importer and not all of the target."""
    path_ms: float = 0.0
    path_new_modules: int = 0


def _statement(arrow: object, graph: ModuleType) -> str:
    """An import statement that loads ``arrow.target`` as the importer's statement does: ``import target``
    for a project module (the arrow's target is a module), the statement itself for any other (``from
    serial.tools import list_ports`` loads more than ``serial.tools``)."""
    if arrow.project:  # type: ignore[attr-defined]
        return f"import {arrow.target}"  # type: ignore[attr-defined]
    tree = ast.parse(graph.MODULES[arrow.source].read_text())  # type: ignore[attr-defined]
    line = arrow.line  # type: ignore[attr-defined]
    return next(
        ast.unparse(n)
        for n in ast.walk(tree)
        if isinstance(n, ast.Import | ast.ImportFrom) and n.lineno == line
    )


def _env(root: Path) -> dict[str, str]:
    return dict(
        os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))
    )


def _run(code: str, root: Path) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=root, env=_env(root), capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"measurement failed:\n{code}\n{done.stderr[-2000:]}")
    return done.stdout.strip().splitlines()[-1]


def _timed(setup: str, statement: str, repeats: int, root: Path) -> tuple[float, list[str]]:
    """Median ms of ``statement`` after ``setup`` in fresh processes, and the modules it loads."""
    code = setup + TIMED.format(statement=statement)
    elapsed, new = json.loads(_run(code, root))
    if not new:
        return 0.0, []
    samples = [elapsed] + [json.loads(_run(code, root))[0] for _ in range(repeats - 1)]
    return round(statistics.median(samples) * 1000, 1), new


def _emulator_modules(root: Path) -> list[str]:
    """The modules the emulator ``info`` starts has loaded once it announces its port (``-X importtime``)."""
    process = subprocess.Popen(
        [sys.executable, "-X", "importtime", *EMULATOR_ARGV], cwd=root, env=_env(root),
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert process.stdout is not None
    process.stdout.readline()  # the announcement: it is serving
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=30)
    rows = [line.split("|") for line in stderr.splitlines() if line.startswith("import time:")]
    return sorted({row[2].strip() for row in rows if len(row) == 3} - {"package"})


def start_up_paths(root: Path) -> dict[str, list[str]]:
    """Each start-up path (as a user types it) -> the modules it loads."""
    commands = {
        "pneumo-bench --help": ("bench", ["--help"]),
        "pneumo-bench --version": ("bench", ["--version"]),
    }
    names = json.loads(
        _run("import json\nfrom bench.cli import command_modules\n"
             "print(json.dumps([getattr(m, 'NAME', None) for m in command_modules()]))", root)
    )  # fmt: skip
    for name in filter(None, names):
        commands[f"pneumo-bench {name} --no-such-option"] = ("bench", [name, "--no-such-option"])
    commands["pneumo-bench info"] = ("bench", ["info"])
    commands["pneumo-emulator --help"] = ("emulator", ["--help"])
    paths = {
        path: json.loads(_run(SETUP_COMMAND.format(program=program, argv=argv) + LOADED, root))
        for path, (program, argv) in commands.items()
    }
    paths["the emulator pneumo-bench info starts"] = _emulator_modules(root)
    return paths


def local_imports(root: Path) -> list[Row]:
    graph = _graph_test(root)
    rows: dict[tuple[str, str], Row] = {}
    for arrow in graph.EVERY_IMPORT:
        if arrow.local:
            key = (arrow.source, arrow.target)
            row = rows.setdefault(key, Row(*key, [], _statement(arrow, graph)))
            row.lines.append(arrow.line)
    return sorted(rows.values(), key=lambda r: (r.importer, r.target))


def measure(root: Path, repeats: int, match: list[str]) -> list[Row]:
    rows = [
        r for r in local_imports(root) if not match or any(m in f"{r.importer} -> {r.target}" for m in match)
    ]
    paths = start_up_paths(root)
    loaded = {path: set(modules) for path, modules in paths.items()}
    for number, row in enumerate(rows, 1):
        setup = SETUP_IMPORTER.format(importer=row.importer)
        row.cost_ms, row.new_modules = _timed(setup, row.statement, repeats, root)
        for path, modules in loaded.items():
            if row.importer in modules and set(row.new_modules) - modules:
                row.path = path
                setup = SETUP_LOADED.format(modules=paths[path])
                row.path_ms, new = _timed(setup, row.statement, repeats, root)
                row.path_new_modules = len(new)
                break
        print(f"[{number}/{len(rows)}] {row.importer} -> {row.target}", file=sys.stderr, flush=True)
    return rows


def verdict(row: Row, limit_ms: float) -> str:
    if row.cost_ms > limit_ms:
        return "cost"
    if row.path_new_modules:
        return "start-up"
    return "move"


def reason(row: Row, limit_ms: float) -> str:
    """The allowlist's entry: the cost, or what moving the import would add to a start-up."""
    if verdict(row, limit_ms) == "cost":
        return f"{row.cost_ms:.0f} ms"
    modules = f"{row.path_new_modules} module{'' if row.path_new_modules == 1 else 's'}"
    path = row.path.replace("the emulator pneumo-bench info starts", "the emulator of info")
    return f"start-up: +{row.path_ms:.0f} ms, {modules}, {path}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="fresh processes per figure (default 3)")
    parser.add_argument("--limit", type=float, default=LIMIT_MS, help="ms beyond the importer (default 50)")
    parser.add_argument("--dict", action="store_true", help="also print the allowlist entries for the test")
    parser.add_argument("--json", type=Path, help="also write the rows to this file")
    parser.add_argument("--loaded", type=Path, help="only write the modules of each start-up path here")
    parser.add_argument("--match", action="append", default=[], help="only imports 'A -> B' containing this")
    parser.add_argument("--root", type=Path, default=ROOT, help="the checkout measured (default this one)")
    options = parser.parse_args(argv)
    root = options.root.resolve()
    if options.loaded:
        options.loaded.write_text(json.dumps(start_up_paths(root), indent=1))
        return 0
    rows = measure(root, options.repeats, options.match)
    print(f"{'importer':34} {'target':34} {'ms':>7} {'new':>4} {'start-up ms':>11}  verdict   lines")
    for row in rows:
        shown = f"{row.path_ms:.1f}" if row.path_new_modules else "-"
        lines = ",".join(map(str, row.lines))
        print(
            f"{row.importer:34} {row.target:34} {row.cost_ms:7.1f} {len(row.new_modules):4} {shown:>11}  "
            f"{verdict(row, options.limit):8}  {lines}"
        )
    if options.json:
        options.json.write_text(json.dumps([row.__dict__ for row in rows], indent=1))
    if options.dict:
        kept: dict[str, dict[str, str]] = {}
        for row in rows:
            if verdict(row, options.limit) != "move":
                kept.setdefault(row.importer, {})[row.target] = reason(row, options.limit)
        print("LOCAL_IMPORTS: dict[str, dict[str, str]] = {")
        for importer, targets in kept.items():
            print(f"    {json.dumps(importer)}: {{")
            for target, why in targets.items():
                print(f"        {json.dumps(target)}: {json.dumps(why)},")
            print("    },")
        print("}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
