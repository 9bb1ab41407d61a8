"""Every command in README.md's ``sh`` blocks runs as written, from a package installed in a temp folder.

The package is installed the README's way (``python3 -m pip install .``, in a copy of the source tree, into a
fresh virtual environment that reuses this interpreter's dependencies); every other command then runs in an
empty folder with that environment first on PATH and nothing of the checkout on PYTHONPATH. Placeholders are
replaced by what earlier commands made: ``URL`` and ``/dev/ttyUSB0`` by the link of the emulator the README
starts, ``mqtt://127.0.0.1:1883`` by a broker of the test's own, ``results/paper-<time>/`` by the results of
the quickstart's campaign, ``RUN.db``, ``FILE.csv`` and ``model.json`` by files of later commands, ``DIR`` by
a new folder. A command that runs until stopped gets SIGINT after a few seconds; every command must exit as
the README's exit-code table says (0). The commands that run this suite itself and its lint (the quickstart's
second command, the Development block) are not run.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
RUN_UNTIL_STOPPED_S = 3.0
COMMAND_TIMEOUT_S = 600.0
SIGINT_TIMEOUT_S = 30.0

pytestmark = pytest.mark.timeout(1200)


@dataclass(frozen=True)
class Command:
    section: str
    text: str


def readme_commands(text: str) -> list[Command]:
    """The commands of the ``sh`` blocks, comments dropped, continuation lines joined, with their section."""
    commands: list[Command] = []
    section = ""
    in_block = False
    pending = ""
    for line in text.splitlines():
        if not in_block and line.startswith("## "):
            section = line[3:].strip()
        if line.strip() == "```sh":
            in_block = True
            continue
        if in_block and line.strip() == "```":
            in_block = False
            continue
        if not in_block:
            continue
        code = re.sub(r"\s+#\s.*$", "", line).rstrip()
        if not code or code.lstrip().startswith("#"):
            continue
        if code.endswith("\\"):
            pending += code[:-1] + " "
            continue
        commands.append(Command(section, (pending + code).strip()))
        pending = ""
    return commands


def runs_until_stopped(command: str) -> bool:
    words = shlex.split(command)
    if words[0] == "pneumo-emulator":
        return "--write-plant-template" not in words
    if words[:2] == ["pneumo-bench", "monitor"]:
        return "--duration" not in words
    if words[:2] == ["pneumo-bench", "bridge"]:
        return "--duration" not in words
    if words[:2] == ["pneumo-bench", "set"]:
        return "--for" not in words
    return words[:2] == ["pneumo-bench", "dashboard"]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Bench:
    """The installed package and the folder the README's commands run in."""

    root: Path
    env: dict[str, str]
    cwd: Path
    subs: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    dirs: int = 0

    def new_dir(self, name: str | None = None) -> str:
        self.dirs += 1
        return str(self.root / (name or f"out-{self.dirs}"))

    def expand(self, command: str) -> str:
        for placeholder, value in self.subs.items():
            command = command.replace(placeholder, value)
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

    def popen(self, command: str) -> subprocess.Popen[str]:
        shell = any(token in command for token in ("&&", "|", ">"))
        args: str | list[str] = command if shell else shlex.split(command)
        return subprocess.Popen(
            args,
            shell=shell,
            executable="/bin/bash" if shell else None,
            cwd=self.cwd,
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )

    def run(self, command: str) -> subprocess.CompletedProcess[str]:
        process = self.popen(command)
        try:
            out, err = process.communicate(timeout=COMMAND_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            out, err = process.communicate()
            pytest.fail(f"{command!r} did not end within {COMMAND_TIMEOUT_S} s:\n{err[-2000:]}")
        return subprocess.CompletedProcess(command, process.returncode, out, err)

    def run_then_interrupt(self, command: str) -> subprocess.CompletedProcess[str]:
        process = self.popen(command)
        time.sleep(RUN_UNTIL_STOPPED_S)
        assert process.poll() is None, f"{command!r} ended by itself:\n{process.communicate()[1][-2000:]}"
        os.kill(process.pid, signal.SIGINT)
        try:
            out, err = process.communicate(timeout=SIGINT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            out, err = process.communicate()
            pytest.fail(f"{command!r} did not stop within {SIGINT_TIMEOUT_S} s of SIGINT:\n{err[-2000:]}")
        return subprocess.CompletedProcess(command, process.returncode, out, err)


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
        if source.is_file():
            destination = target / name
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
    )
    cwd = root / "work"
    (cwd / "docs").mkdir(parents=True)
    shutil.copy2(ROOT / "docs" / "protocol.md", cwd / "docs" / "protocol.md")  # what --update rewrites
    yield Bench(root=root, env=env, cwd=cwd)


@pytest.fixture(scope="module")
def broker(bench: Bench) -> Iterator[str]:
    mosquitto = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    port = free_port()
    config = bench.root / "mosquitto.conf"
    config.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
    process = subprocess.Popen(
        [mosquitto, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 10
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            assert time.monotonic() < deadline, "mosquitto did not start (apt-get install mosquitto)"
            time.sleep(0.05)
    yield f"mqtt://127.0.0.1:{port}"
    process.terminate()
    process.wait(timeout=10)


def test_the_readme_commands_run_as_written_from_an_installed_package(bench: Bench, broker: str) -> None:
    commands = readme_commands(README.read_text())
    development = [c for c in commands if c.section == "Development"]
    assert development and all("pytest" in c.text or "ruff" in c.text for c in development)
    suite = [c for c in commands if "pytest" in c.text]
    assert [c.section for c in suite] == ["Quickstart", "Development"] and suite[0].text == suite[1].text
    commands = [c for c in commands if c.section != "Development" and c not in suite]
    install = [c for c in commands if c.text.startswith("python3 -m pip install")]
    assert install[0].text == "python3 -m pip install ."  # the quickstart's, before any other command
    linked = [c for c in commands if "--link /tmp/pneumo0" in c.text]
    assert len(linked) == 1, "the README starts one emulator on the link its other commands use"

    source = source_copy(bench.root / "src")
    for step in install:  # in the source folder, as the README says ("in this folder")
        done = subprocess.run(
            shlex.split(step.text), cwd=source, env=bench.env, capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, f"{step.text}: {done.stderr[-3000:]}"
    python = Path(bench.env["VIRTUAL_ENV"]) / "bin" / "python3"
    where = subprocess.run(
        [str(python), "-c", "import bench; print(bench.__file__)"], cwd=bench.cwd, env=bench.env,
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert str(bench.root / "venv") in where.stdout and str(ROOT) not in where.stdout

    link = str(bench.root / "pneumo0")
    bench.subs.update({"/dev/ttyUSB0": link, "/tmp/pneumo0": link, "mqtt://127.0.0.1:1883": broker})
    emulator = bench.popen(bench.expand(linked[0].text))
    deadline = time.monotonic() + 30
    while not os.path.exists(link):
        assert emulator.poll() is None, emulator.communicate()[1][-2000:]
        assert time.monotonic() < deadline, "the README's emulator did not publish its link"
        time.sleep(0.05)
    bench.subs["URL"] = link
    ran: list[str] = []
    try:
        for command in commands:
            if command in install or command in linked:
                continue
            text = bench.expand(command.text)
            result = bench.run_then_interrupt(text) if runs_until_stopped(text) else bench.run(text)
            assert result.returncode == 0, f"{text!r} exited {result.returncode}:\n{result.stderr[-3000:]}"
            bench.outputs[command.text] = result.stdout
            ran.append(text)
            if command.text == "pneumo-bench campaign run paper":
                (results,) = (bench.cwd / "results").glob("paper-*")
                bench.subs["results/paper-<time>/"] = str(results)
                bench.subs["RUN.db"] = str(results / "runs" / "simulation" / "ident_square.r1.db")
                assert (
                    result.stdout.strip().splitlines()[-1]
                    == f"report: {results.relative_to(bench.cwd)}/report.md"
                )
    finally:
        os.kill(emulator.pid, signal.SIGINT)
        _, emulator_err = emulator.communicate(timeout=SIGINT_TIMEOUT_S)
    assert emulator.returncode == 0, emulator_err[-2000:]
    assert not os.path.exists(link), "the emulator removes its link when it stops"

    out = bench.outputs
    assert "paper" in out["pneumo-bench campaign list"]
    assert link in out["pneumo-bench ports"], "ports lists the running emulator by its link"
    info = out["pneumo-bench info --port URL"]
    assert "board    0x10" in info and "board    0x11" in info, info
    assert (bench.cwd / "pneumo_protocol.h").stat().st_size > 1000
    assert Path(bench.subs["model.json"]).is_file()
    assert len(ran) == len(commands) - len(install) - 1
