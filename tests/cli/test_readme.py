"""Every command in README.md's and docs/*.md's ``sh`` blocks runs as written, from a package installed in a
temp folder, and does what it says.

The package is installed the README's way (``python3 -m pip install .`` and its extras, in a copy of the
source tree, into a fresh virtual environment that reuses this interpreter's dependencies), once for both
tests; every other command then runs in an empty folder with that environment first on PATH and nothing of
the checkout on PYTHONPATH. One emulator, started by the README's own command, serves every ``--port URL``.
Placeholders are replaced by what earlier commands made or by components of the test's own:

- ``URL`` and ``/dev/ttyUSB0``: the link of the README's emulator; ``/tmp/pneumo0``: that link in the README,
  the docs' own emulator where a docs block starts one on it (docs/firmware.md);
- ``mqtt://127.0.0.1:1883``, ``mqtt://broker.lab:1883``: a mosquitto of the test's own;
  ``mqtts://ops@broker.lab:8883?ca=/etc/lab-ca.pem``: a TLS mosquitto with a CA and a user ``ops`` of the
  test's own (the password in PNEUMO_MQTT_PASSWORD, as docs/mqtt.md says);
- ``results/paper-<time>/``, ``results/sweeps/robustness-<time>/``, ``RUN.db``, ``FILE.csv``, ``model.json``:
  what earlier commands wrote; ``DIR``: a new folder; ``SCHEDULER``: 127.0.0.1.

A command that runs until stopped (an emulator, a bridge, a dashboard, ``monitor``, ``set`` without
``--for``) gets SIGINT once it does what it is for (its page answers, its telemetry arrives, or after a few
seconds) and must end 0; a docs command ending with ``&`` runs in the background for the rest of its block.
What runs only in part, or not at all, is listed in PARTIAL and SKIPPED with the reason. Duplicates (the
same install in the README and a doc) run once.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from docs_runner import (
    Command,
    Subscriber,
    Watched,
    markdown_commands,
    mosquitto,
    port_is_free,
    serves_its_page,
)

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
RUN_UNTIL_STOPPED_S = 3.0
COMMAND_TIMEOUT_S = 900.0
WAIT_S = 240.0
MQTT_PASSWORD = "pneumo-test-password"
INLINE_PLACEHOLDERS = frozenset({"SCHEDULER"})

pytestmark = pytest.mark.timeout(2400)

SKIPPED: dict[str, str] = {
    "make -C firmware/targets/avr flash-bridge PORT=/dev/ttyACM0": "flashes a real Arduino Uno on a serial "
    "port (avrdude): there is none here",
    "make -C firmware/targets/avr flash-actuator PORT=/dev/ttyACM1": "flashes a real Arduino Uno: none here",
    "python3 -m pytest tests/firmware_c tests/firmware_avr -q": "runs this suite's own firmware tests from a "
    "source checkout: the suite runs them (tests/firmware_c, tests/firmware_avr)",
    "python3 benchmarks/bench_firmware.py": "a benchmark from the source checkout (benchmarks/ is not "
    "installed); it measures for minutes, and benchmarks are run on their own, not by the suite",
    "python3 scripts/firmware_campaign.py": "runs the whole paper campaign on three firmwares from the "
    "source checkout (about 8 minutes on two cores): a measurement script, run on its own like benchmarks",
    "pneumo-bench campaign run paper --firmware python --out results/paper-python": "the first of the "
    "equivalence measurement's two whole paper campaigns (docs/firmware.md), which firmware_campaign.py "
    "runs and compares; the suite compares the firmwares' campaigns in tests/firmware_c and "
    "tests/firmware_avr",
    "pneumo-bench campaign run paper --firmware c --out results/paper-c": "the second campaign of that "
    "measurement (see the line above)",
    "python3 scripts/compare_firmware.py results/paper-python results/paper-c": "compares the two campaigns "
    "above with a script of the source checkout (scripts/ is not installed)",
}
"""Docs commands that are not run here, and why."""

IN_CHECKOUT: frozenset[str] = frozenset(
    {
        "make -C firmware/targets/avr",
        "make -C firmware/targets/avr BRIDGE_BOARDS=6",
        "make -C firmware/targets/m0",
        "make -C firmware/targets/host",
    }
)
"""Docs commands of a source checkout's folders (the firmware's builds): run in the copy of the checkout the
package was installed from, as the docs say."""

PAPER_ONCE = (
    "the paper campaign runs to its end once, in the README's quickstart; here it runs until what this "
    "option adds has shown, then Ctrl-C stops it (exit 130, its completed runs kept)"
)
SWEEP_PART = (
    "a built-in sweep is 128 tasks, minutes on two cores (tests/sweep runs the built-in sweeps end to end on "
    "a reduced budget); here it runs until tasks complete, then Ctrl-C stops it (exit 130) as a user stops "
    "one to resume later"
)
PARTIAL: dict[str, tuple[str, str]] = {
    "pneumo-bench campaign run paper --dashboard": ("page", PAPER_ONCE),
    "pneumo-bench campaign run paper --dashboard 127.0.0.1:8051 --dashboard-linger 0": ("page", PAPER_ONCE),
    "pneumo-bench campaign run paper --mqtt mqtt://127.0.0.1:1883": ("mqtt-experiment", PAPER_ONCE),
    "pneumo-bench campaign run paper --firmware c": ("campaign-runs", PAPER_ONCE),
    "pneumo-bench campaign run paper --firmware avr": ("campaign-run", PAPER_ONCE),
    "pneumo-bench sweep run robustness": ("sweep-task", SWEEP_PART),
    "pneumo-bench sweep run robustness --max-tasks 8": ("sweep-task", SWEEP_PART),
    "pneumo-bench sweep resume results/sweeps/robustness-<time>/": ("sweep-task", SWEEP_PART),
    "pneumo-bench sweep run robustness --scheduler tcp://SCHEDULER:8786": ("sweep-task", SWEEP_PART),
}
"""Docs commands run in part: (what is waited for before Ctrl-C, why not to the end)."""

SERVICES: dict[str, str] = {
    "dask scheduler --port 8786": "the next commands of its block use it (the docs run it elsewhere)",
    "dask worker tcp://SCHEDULER:8786 --nthreads 1 --nworkers 8": "the next commands of its block use it",
}
"""Docs commands that serve the rest of their block: started in the background like a ``&`` command."""


def runs_until_stopped(command: str) -> bool:
    words = shlex.split(command)
    if words[0] == "pneumo-emulator":
        return "--write-plant-template" not in words
    if words[:2] in (["pneumo-bench", "monitor"], ["pneumo-bench", "bridge"]):
        return "--duration" not in words
    if words[:2] == ["pneumo-bench", "set"]:
        return "--for" not in words
    return words[:2] == ["pneumo-bench", "dashboard"]


def normalised(command: str) -> str:
    """The command as a duplicate of another is recognised (``pip`` is ``python3 -m pip``)."""
    return re.sub(r"^pip ", "python3 -m pip ", command.strip())


@dataclass
class Bench:
    """The installed package, the folder the commands run in, what earlier commands made."""

    root: Path
    env: dict[str, str]
    cwd: Path
    source: Path
    subs: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    ran: set[str] = field(default_factory=set)
    dirs: int = 0

    def new_dir(self, name: str | None = None) -> str:
        self.dirs += 1
        return str(self.root / (name or f"out-{self.dirs}"))

    def expand(self, command: str) -> str:
        """``command`` with its placeholders replaced: each a whole word of the command (``model.json``,
        not the end of ``ident-position/model.json``), ``SCHEDULER`` wherever it is."""
        for placeholder, value in sorted(self.subs.items(), key=lambda kv: -len(kv[0])):
            if placeholder in INLINE_PLACEHOLDERS:
                command = command.replace(placeholder, value)
            else:
                pattern = rf"(?<!\S){re.escape(placeholder)}(?!\S)"
                command = re.sub(pattern, value.replace("\\", "\\\\"), command)
        out_dir = None
        if "--from-csv" in command:
            out_dir = self.new_dir("csv-model")
            self.subs["model.json"] = str(Path(out_dir) / "model.json")
        elif command.startswith("pneumo-bench export"):
            out_dir = self.new_dir("export")
            self.subs["FILE.csv"] = str(Path(out_dir) / "ident_square.r1-run1.csv")
        while re.search(r"\bDIR\b", command):
            command = re.sub(r"\bDIR\b", out_dir or self.new_dir(), command, count=1)
        return command

    def start(self, command: str, env: dict[str, str] | None = None) -> Watched:
        return Watched(command, self.cwd, env or self.env)

    def run(self, command: str) -> Watched:
        watched = self.start(command)
        watched.finish(COMMAND_TIMEOUT_S)
        return watched

    def run_then_interrupt(self, command: str, ready: Callable[[Watched], bool] | None = None) -> Watched:
        watched = self.start(command)
        if ready is None:
            time.sleep(RUN_UNTIL_STOPPED_S)
            assert watched.process.poll() is None, f"{command!r} ended by itself:\n{watched.tail()}"
        else:
            watched.wait_for(ready, WAIT_S, "sign of work")
        watched.interrupt()
        return watched


def source_copy(target: Path) -> Path:
    """The checkout's tracked files (what a clone holds), copied to ``target``."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=False, text=True)
    if listed.returncode != 0:
        shutil.copytree(
            ROOT, target, ignore=shutil.ignore_patterns(".git", "results", "__pycache__", "*.egg-info")
        )
        return target
    for name in filter(None, listed.stdout.split("\0")):
        source = ROOT / name
        destination = target / name
        if source.is_symlink():  # as a clone has it (emulator/cfirmware/firmware links the C sources)
            destination.parent.mkdir(parents=True, exist_ok=True)
            destination.symlink_to(os.readlink(source))
        elif source.is_file():
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, destination)
    return target


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Bench]:
    root = tmp_path_factory.mktemp("readme")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(
        PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}",
        VIRTUAL_ENV=str(venv),
        PNEUMO_HIL_RUNTIME_DIR=str(root / "runtime"),
        MPLBACKEND="Agg",
        PIP_DISABLE_PIP_VERSION_CHECK="1",
        PNEUMO_MQTT_PASSWORD=MQTT_PASSWORD,
    )
    cwd = root / "work"
    (cwd / "docs").mkdir(parents=True)
    shutil.copy2(ROOT / "docs" / "protocol.md", cwd / "docs" / "protocol.md")  # what --update rewrites
    yield Bench(root=root, env=env, cwd=cwd, source=source_copy(root / "src"))


def readme_commands() -> list[Command]:
    return markdown_commands(README.read_text(), "README.md")


@pytest.fixture(scope="module")
def installed(bench: Bench) -> list[str]:
    """The README's install commands, run in the source folder as it says ("in this folder"), once."""
    installs = [
        c.text
        for c in readme_commands()
        if c.text.startswith("python3 -m pip install") and "pytest" not in c.text
    ]
    assert installs[0] == "python3 -m pip install ."  # the quickstart's, before any other command
    for text in installs:
        done = subprocess.run(
            shlex.split(text), cwd=bench.source, env=bench.env, capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, f"{text}: {done.stderr[-3000:]}"
        bench.ran.add(normalised(text))
    python = Path(bench.env["VIRTUAL_ENV"]) / "bin" / "python3"
    where = subprocess.run(
        [str(python), "-c", "import bench; print(bench.__file__)"], cwd=bench.cwd, env=bench.env,
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert str(bench.root / "venv") in where.stdout and str(ROOT) not in where.stdout
    return installs


@pytest.fixture(scope="module")
def broker(bench: Bench) -> Iterator[dict[str, object]]:
    with mosquitto(bench.root / "broker") as info:
        yield info


@pytest.fixture(scope="module")
def tls_broker(bench: Bench) -> Iterator[dict[str, object]]:
    with mosquitto(bench.root / "tls-broker", tls=True, users={"ops": MQTT_PASSWORD}) as info:
        yield info


@pytest.fixture(scope="module")
def readme_emulator(bench: Bench, installed: list[str], broker: dict[str, object]) -> Iterator[Watched]:
    """The emulator the README starts on /tmp/pneumo0 (here a link of the test's own), for both tests."""
    linked = [c for c in readme_commands() if "--link /tmp/pneumo0" in c.text]
    assert len(linked) == 1, "the README starts one emulator on the link its other commands use"
    link = str(bench.root / "pneumo0")
    url = f"mqtt://127.0.0.1:{broker['port']}"
    bench.subs.update({"/dev/ttyUSB0": link, "/tmp/pneumo0": link, "mqtt://127.0.0.1:1883": url, "URL": link})
    emulator = bench.start(bench.expand(linked[0].text))
    emulator.wait_for(lambda _: os.path.exists(link), 60, "link")
    bench.ran.add(normalised(linked[0].text))
    yield emulator
    if emulator.process.poll() is None:
        emulator.interrupt()


def test_the_readme_commands_run_as_written_from_an_installed_package(
    bench: Bench, installed: list[str], readme_emulator: Watched
) -> None:
    commands = readme_commands()
    development = [c for c in commands if c.section == "Development"]
    assert development and all("pytest" in c.text or "ruff" in c.text for c in development)
    suite = [c for c in commands if "pytest" in c.text]
    assert [c.section for c in suite] == ["Quickstart", "Development"] and suite[0].text == suite[1].text
    commands = [c for c in commands if c.section != "Development" and c not in suite]
    link = bench.subs["URL"]
    ran: list[str] = []
    for command in commands:
        if normalised(command.text) in bench.ran:
            continue  # the installs and the emulator: the fixtures ran them
        text = bench.expand(command.text)
        result = bench.run_then_interrupt(text) if runs_until_stopped(text) else bench.run(text)
        code = result.process.returncode
        assert code == 0, f"{text!r} exited {code}:\n{result.tail()}"
        bench.outputs[command.text] = result.stdout
        bench.ran.add(normalised(command.text))
        ran.append(text)
        if command.text == "pneumo-bench campaign run paper":
            (results,) = (bench.cwd / "results").glob("paper-*")
            bench.subs["results/paper-<time>/"] = str(results)
            bench.subs["RUN.db"] = str(results / "runs" / "simulation" / "ident_square.r1.db")
            assert (
                result.stdout.strip().splitlines()[-1]
                == f"report: {results.relative_to(bench.cwd)}/report.md"
            )

    out = bench.outputs
    assert "paper" in out["pneumo-bench campaign list"]
    assert link in out["pneumo-bench ports"], "ports lists the running emulator by its link"
    assert "observers at socket://127.0.0.1:" in out["pneumo-bench ports"]
    info = out["pneumo-bench info --port URL"]
    assert "board    0x10" in info and "board    0x11" in info, info
    got = out["pneumo-bench get --port URL POSITION KS FORCE_LIMIT"]
    assert re.search(r"POSITION\s+\d+\.\d{2} mm", got) and re.search(r"KS\s+\d\.\d{3} N/mm", got), got
    assert (bench.cwd / "pneumo_protocol.h").stat().st_size > 1000
    assert Path(bench.subs["model.json"]).is_file()
    assert len(ran) == len(commands) - len(installed) - 1  # all but the installs and the emulator


# --- docs/*.md -------------------------------------------------------------------------------------------
def docs_commands() -> list[Command]:
    return [c for doc in DOCS for c in markdown_commands(doc.read_text(), f"docs/{doc.name}")]


def test_the_skip_and_partial_lists_name_commands_the_docs_hold() -> None:
    texts = {c.text for c in docs_commands()}
    for table in (SKIPPED, PARTIAL, SERVICES, IN_CHECKOUT):
        stale = sorted(set(table) - texts)
        assert not stale, f"no docs command is {stale}: update the list with the docs"


@dataclass
class DocsRun:
    """What the docs commands need beside the bench: brokers, a subscriber per broker, the background
    processes of the current block, what was run in part or skipped."""

    bench: Bench
    broker: dict[str, object]
    tls: dict[str, object]
    plain: Subscriber
    secure: Subscriber
    background: list[Watched] = field(default_factory=list)
    partial: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    block: tuple[str, int] | None = None

    def end_block(self) -> None:
        for watched in reversed(self.background):
            code = watched.interrupt()
            assert code in (0, 130) or watched.command.startswith("dask"), f"{watched.command}: {code}"
        self.background.clear()


def _ready_condition(kind: str, run: DocsRun, started: float) -> Callable[[Watched], bool]:
    """What a partial run waits for before its Ctrl-C."""
    cwd = run.bench.cwd
    if kind == "page":
        return serves_its_page
    if kind == "mqtt-experiment":  # an experiment of this campaign, published after it started
        since = len(run.plain.messages)
        return lambda _: run.plain.seen('"event":"experiment_finished"', '"campaign":"paper"', since=since)
    if kind in ("campaign-run", "campaign-runs"):
        wanted = 1 if kind == "campaign-run" else 3

        def runs_recorded(_: Watched) -> bool:
            fresh = [p for p in cwd.glob("results/paper-*/runs/*/*.db") if p.stat().st_mtime >= started]
            return len(fresh) >= wanted

        return runs_recorded
    if kind == "sweep-task":
        return lambda watched: re.search(r"^\[\d+/\d+\] task", watched.stderr, re.M) is not None
    raise AssertionError(kind)


def _until_stopped_ready(text: str, run: DocsRun) -> Callable[[Watched], bool] | None:
    """What a command that runs until stopped is for, to be seen before its Ctrl-C (None: a few seconds)."""
    words = shlex.split(text)
    if words[:2] == ["pneumo-bench", "dashboard"]:
        return serves_its_page
    if words[:2] == ["pneumo-bench", "bridge"]:
        bench_id = words[words.index("--bench-id") + 1] if "--bench-id" in words else "bench0"
        subscriber = run.secure if "mqtts://" in text else run.plain
        since = len(subscriber.messages)
        return lambda _: subscriber.seen(f"pneumo/v1/{bench_id}/0x10/telemetry", since=since)
    if words[0] == "pneumo-emulator" and "--link" in words:
        link = words[words.index("--link") + 1]
        return lambda _: os.path.exists(link)
    if words[:2] == ["dask", "scheduler"]:
        return lambda watched: "Scheduler at" in watched.stderr
    if words[:2] == ["dask", "worker"]:
        return lambda watched: "Registered to" in watched.stderr
    return None


def _substitutions(run: DocsRun, command: Command) -> None:
    """The docs' placeholders for ``command``'s file (see the module doc)."""
    bench = run.bench
    tls = run.tls
    bench.subs.update(
        {
            "mqtt://broker.lab:1883": f"mqtt://127.0.0.1:{run.broker['port']}",
            "mqtts://ops@broker.lab:8883?ca=/etc/lab-ca.pem": f"mqtts://ops@127.0.0.1:{tls['port']}?ca={tls['ca']}",
            "SCHEDULER": "127.0.0.1",
        }
    )
    if command.source == "docs/firmware.md":
        bench.subs["/tmp/pneumo0"] = str(bench.root / "c-pneumo0")  # the block's own C-firmware emulator
        bench.subs["/tmp/pneumo1"] = str(bench.root / "avr-pneumo1")  # and its AVR image's
    else:
        bench.subs["/tmp/pneumo0"] = bench.subs["URL"]


def _after(command: Command, text: str, watched: Watched, run: DocsRun) -> None:
    """What the command is for, checked once it ran; placeholders it makes for later commands."""
    bench = run.bench
    words = shlex.split(text)
    if words[:3] == ["pneumo-bench", "identify", "--model"] and "--out" in words:
        out = Path(bench.cwd, words[words.index("--out") + 1])
        model = json.loads((out / "model.json").read_text())
        assert model["fit_pct"] > 0 and model["stable"], model["fit_pct"]
        if (
            words[words.index("--model") + 1] == "position"
        ):  # FILE.csv: the bench's export of its estimation run
            db, run_id = (
                model["sources"][0].split("#run")[0],
                model["sources"][0].split("#run")[1].split("/")[0],
            )
            exported = bench.run(f"pneumo-bench export {db} --csv --out {bench.root / 'ident-export'}")
            assert exported.process.returncode == 0, exported.tail()
            bench.subs["FILE.csv"] = str(bench.root / "ident-export" / f"{Path(db).stem}-run{run_id}.csv")
    if "--from-csv" in words:
        assert "rows: mode=5" in watched.stdout, watched.stdout  # the bench's own export: its excitation rows
    if words[:2] == ["pneumo-bench", "design"] and "--apply" in words:
        assert "applied" in watched.stdout + watched.stderr, watched.tail()
    if words[:2] == ["pneumo-bench", "info"]:
        assert "board    0x10" in watched.stdout and "board    0x11" in watched.stdout, watched.tail()
    if words[:2] == ["pneumo-bench", "dashboard"] and "--db" in words:
        assert Path(bench.cwd, words[words.index("--db") + 1]).stat().st_size > 0
    if words[:2] == ["pneumo-bench", "monitor"] and "--mqtt" in words:
        assert re.search(r"tick\s+\d+\s+t\s+", watched.stdout), watched.tail()  # samples through the broker
    if words[:2] == ["pneumo-bench", "get"] and "--mqtt" in words:
        assert re.search(r"POSITION\s+\d+\.\d{2} mm", watched.stdout), watched.tail()
    if words == ["pneumo-bench", "sweep", "run", "robustness"]:  # the one resume and report then name
        (folder,) = bench.cwd.glob("results/sweeps/robustness-*")
        bench.subs["results/sweeps/robustness-<time>/"] = str(folder) + "/"
    if words[:3] == ["pneumo-bench", "sweep", "report"]:
        assert "report" in watched.stdout + watched.stderr
    if "c-header" in words:
        assert (bench.cwd / "build" / "pneumo_protocol.h").stat().st_size > 1000


def _run_docs_command(command: Command, run: DocsRun) -> None:
    bench = run.bench
    if (command.source, command.block) != run.block:
        run.end_block()
        run.block = (command.source, command.block)
    if command.text in SKIPPED:
        run.skipped.append(command.text)
        return
    if normalised(command.text) in bench.ran:
        return  # the same command ran before (an install in the README and a doc)
    _substitutions(run, command)
    text = bench.expand(command.text)
    words = shlex.split(text)
    if command.background or command.text in SERVICES:
        if words[:2] == ["dask", "scheduler"]:
            port = int(words[words.index("--port") + 1])
            assert port_is_free(port), f"{text}: port {port} is taken on this machine"
        watched = bench.start(text)
        ready = _until_stopped_ready(text, run)
        if ready is not None:
            watched.wait_for(ready, WAIT_S, "readiness")
        run.background.append(watched)
    elif command.text in PARTIAL:
        kind, _ = PARTIAL[command.text]
        started = time.time()
        watched = bench.start(text)
        watched.wait_for(_ready_condition(kind, run, started), WAIT_S, kind)
        code = watched.interrupt()
        assert code == 130, f"{text!r} (stopped by Ctrl-C) exited {code}:\n{watched.tail()}"
        run.partial.append(command.text)
    elif runs_until_stopped(text):
        watched = bench.run_then_interrupt(text, _until_stopped_ready(text, run))
        assert watched.process.returncode == 0, (
            f"{text!r} exited {watched.process.returncode}:\n{watched.tail()}"
        )
    elif command.text in IN_CHECKOUT:
        watched = Watched(text, bench.source, bench.env)
        watched.finish(COMMAND_TIMEOUT_S)
        assert watched.process.returncode == 0, (
            f"{text!r} exited {watched.process.returncode}:\n{watched.tail()}"
        )
    else:
        watched = bench.run(text)
        assert watched.process.returncode == 0, (
            f"{text!r} exited {watched.process.returncode}:\n{watched.tail()}"
        )
    if not (command.background or command.text in SERVICES):
        _after(command, text, watched, run)
    bench.ran.add(normalised(command.text))


def test_every_docs_command_runs_as_written_from_an_installed_package(
    bench: Bench,
    installed: list[str],
    readme_emulator: Watched,
    broker: dict[str, object],
    tls_broker: dict[str, object],
) -> None:
    commands = docs_commands()
    assert {c.source for c in commands} >= {"docs/dashboard.md", "docs/design.md", "docs/mqtt.md"}
    plain = Subscriber("127.0.0.1", int(str(broker["port"])), ["pneumo/v1/#"])
    secure = Subscriber(
        "127.0.0.1", int(str(tls_broker["port"])), ["pneumo/v1/#"],
        ca=Path(str(tls_broker["ca"])), username="ops", password=MQTT_PASSWORD,
    )  # fmt: skip
    run = DocsRun(bench, broker, tls_broker, plain, secure)
    try:
        for command in commands:
            _run_docs_command(command, run)
        run.end_block()
    finally:
        for watched in run.background:
            watched.kill()
        plain.close()
        secure.close()
    assert set(run.skipped) == set(SKIPPED)  # every listed command met (some appear in two blocks)
    assert set(run.partial) == set(PARTIAL)
    assert plain.seen("pneumo/v1/bench0/0x10/telemetry") and secure.seen("pneumo/v1/lab-a/0x10/telemetry")


def test_the_readme_emulator_stops_cleanly_and_removes_its_link(
    bench: Bench, readme_emulator: Watched
) -> None:
    code = readme_emulator.interrupt()
    assert code == 0, readme_emulator.tail()
    assert not os.path.exists(bench.subs["URL"]), "the emulator removes its link when it stops"
