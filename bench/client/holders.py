"""Who holds a port, as a program that is refused it can be told: the holder records of this machine.

A port has one host in charge (docs/protocol.md, "Ownership"): a real serial port has one opener, an
emulator's bridge one holder. The refusal itself carries no name (the open fails busy, the bridge answers
OTHER_HOST), so each bench program that opens a port to command through it leaves a small record in the
runtime folder (where emulators announce themselves, ``pneumo-bench ports``): the port, the program, its
process, user and host, since when, and how others can reach it (its MQTT bench, its dashboard page, the
boards it accepts commands for). A refused program reads the record of its port and says who holds it, since
when and how to watch or command through it; on an emulator, that observers attach to its observer endpoint.

A record names its port by what it is, not by the URL typed: an emulator by its process (so the pty, its
link and its TCP port are one port), a device file by its real path. Records of processes that are gone
are ignored; a record is marked released when its program lets the port go, and kept a little while, so a
refused host can tell that the other one has just left and when its hold on the bridge clears.

Best effort: a record that cannot be written or read changes nothing but the message.
"""

from __future__ import annotations

import contextlib
import getpass
import hashlib
import json
import os
import socket
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench.launcher import running_emulators, runtime_dir

HOLDER_PREFIX = "holder-"
RELEASED_KEEP_S: float = 60.0
"""A released record is kept this long (then removed by the next reader)."""


def program() -> str:
    """This process's name in its records: ``pneumo-bench <command>`` for the command line, else the
    interpreter and script."""
    argv = sys.argv
    first = Path(argv[0]).as_posix() if argv and argv[0] else ""
    if first.endswith(("pneumo-bench", "bench/__main__.py", "bench/cli/__main__.py")):
        command = next((arg for arg in argv[1:] if not arg.startswith("-")), "")
        return f"pneumo-bench {command}".strip()
    return " ".join([Path(sys.executable).name, *argv[:1]]).strip() or "a Python program"


def _runtime_dir() -> Path:
    return runtime_dir()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def emulator_of(url: str) -> dict[str, Any] | None:
    """The announcement of the running emulator ``url`` reaches (its pty, link, TCP or observer URL, or any
    endpoint of its ``endpoints`` map, such as ``rfc2217://``)."""

    wanted = _canonical(url)
    for info in running_emulators():
        endpoints = info.get("endpoints")
        known = [info.get(key) for key in ("pty", "link", "tcp", "observe", "url")]
        known += list(endpoints.values()) if isinstance(endpoints, dict) else []
        if any(isinstance(value, str) and _canonical(value) == wanted for value in known):
            return info
    return None


def _canonical(url: str) -> str:
    if "://" in url:
        return url.strip().lower().rstrip("/")
    with contextlib.suppress(OSError):
        return os.path.realpath(url)
    return url


def port_key(url: str) -> str:
    """What a record names: ``emulator <pid>`` for an emulator's endpoints, else the device's real path."""
    info = emulator_of(url)
    if info is not None:
        return f"emulator {info.get('pid')}"
    return _canonical(url)


@dataclass
class HolderRecord:
    """One program's hold on one port."""

    key: str
    url: str
    program: str
    pid: int
    user: str
    host: str
    since: float
    released: float | None = None
    reach: dict[str, Any] = field(default_factory=dict)
    """How others reach the boards through this program: ``mqtt`` (URL, no password), ``bench_id``,
    ``commands`` (boards its MQTT bridge accepts commands for), ``dashboard`` (its page),
    ``dashboard_commands`` (boards the page may command)."""

    @property
    def live(self) -> bool:
        return self.released is None and _alive(self.pid)

    def who(self) -> str:
        started = time.strftime("%H:%M:%S", time.localtime(self.since))
        return f"{self.program} (pid {self.pid}, {self.user}@{self.host}, since {started})"

    def how_to_reach(self) -> list[str]:
        """What a refused user can do, from what this holder offers."""
        reach = self.reach
        hints = []
        if reach.get("mqtt"):
            bench = reach.get("bench_id", "bench0")
            hints.append(
                "watch through its MQTT bridge: pneumo-bench monitor --mqtt "
                f"{reach['mqtt']} --bench-id {bench} (and get --mqtt ... REG to read registers)"
            )
            boards = reach.get("commands") or []
            if boards:
                hints.append(
                    f"command boards {', '.join(boards)} through it: MQTT cmd/ topics (docs/mqtt.md)"
                )
            else:
                hints.append(
                    "it accepts no commands: start it with --enable-commands ADDR to command through it"
                )
        if reach.get("dashboard"):
            page = f"its dashboard page {reach['dashboard']} (the token is in its output)"
            boards = reach.get("dashboard_commands") or []
            command = f"; command boards {', '.join(boards)} there" if boards else ""
            hints.append(f"watch on {page}{command}")
        return hints


class HolderHandle:
    """This process's record of one port; :meth:`update` adds how to reach it, :meth:`release` lets go."""

    def __init__(self, record: HolderRecord, path: Path | None) -> None:
        self.record = record
        self._path = path

    def update(self, **reach: Any) -> None:
        """Add ways to reach the boards through this program (see :attr:`HolderRecord.reach`)."""
        self.record.reach.update(reach)
        self._write()

    def release(self) -> None:
        """The port is let go: the record says since when (other hosts then know the hold clears)."""
        if self.record.released is None:
            self.record.released = time.time()
            self._write()

    def _write(self) -> None:
        if self._path is None:
            return
        with contextlib.suppress(OSError):
            temporary = self._path.with_suffix(".tmp")
            temporary.write_text(json.dumps(asdict(self.record)) + "\n")
            temporary.replace(self._path)


def hold(url: str, reach: dict[str, Any] | None = None) -> HolderHandle:
    """Record that this process holds ``url`` from now on."""
    key = port_key(url)
    record = HolderRecord(
        key=key,
        url=url,
        program=program(),
        pid=os.getpid(),
        user=_user(),
        host=socket.gethostname(),
        since=time.time(),
        reach=dict(reach or {}),
    )
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    path: Path | None = _runtime_dir() / f"{HOLDER_PREFIX}{digest}-{os.getpid()}.json"
    try:
        assert path is not None
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError:
        path = None
    handle = HolderHandle(record, path)
    handle._write()
    _remove_stale(time.time())
    return handle


def _remove_stale(now: float) -> None:
    """Remove the records of programs gone or released more than RELEASED_KEEP_S ago (any port)."""
    for path in _runtime_dir().glob(f"{HOLDER_PREFIX}*.json"):
        try:
            if now - path.stat().st_mtime <= RELEASED_KEEP_S:
                continue
            data = json.loads(path.read_text())
            pid = int(data.get("pid", 0))
            if data.get("released") is not None or pid <= 0 or not _alive(pid):
                path.unlink()
        except (OSError, ValueError, TypeError):
            continue


def _user() -> str:
    try:
        return getpass.getuser()
    except Exception:  # no user name in this environment (a container): the uid says enough
        return str(os.getuid())


def records(url: str, own: HolderHandle | None = None) -> list[HolderRecord]:
    """The records of the port ``url`` reaches, live ones first, then newest first, without ``own`` (the
    asking client's record); stale ones are removed."""
    key = port_key(url)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    found = []
    folder = _runtime_dir()
    if not folder.is_dir():
        return []
    now = time.time()
    for path in folder.glob(f"{HOLDER_PREFIX}{digest}-*.json"):
        try:
            data = json.loads(path.read_text())
            record = HolderRecord(**data)
        except (OSError, ValueError, TypeError):
            continue
        gone = record.released is not None or not _alive(record.pid)
        ended = record.released if record.released is not None else path.stat().st_mtime
        if gone and now - ended > RELEASED_KEEP_S:
            with contextlib.suppress(OSError):
                path.unlink()
            continue
        if own is not None and own._path == path:
            continue
        if record.key == key:
            if record.released is None and not _alive(record.pid):
                record.released = ended  # it died holding the port: its hold ended at its last word
            found.append(record)
    found.sort(key=lambda r: (r.live, r.since), reverse=True)
    return found


@dataclass(frozen=True)
class Refusal:
    """What a refused program says, and how long to wait when the holder has just left (None: it has not)."""

    message: str
    wait_s: float | None = None


def describe_refusal(url: str, hold_s: float, *, bridge: bool, own: HolderHandle | None = None) -> Refusal:
    """Why ``url`` is refused, naming its holder when this machine knows it. ``bridge``: the refusal is the
    bridge's OTHER_HOST (an emulator's bridge is held), else the port would not open (busy). ``own``: the
    asking client's own record, left out."""
    found = records(url, own)
    live = next((r for r in found if r.live), None)
    emulator = emulator_of(url)
    observe = emulator.get("observe") if emulator else None
    watch = (
        f"; watch meanwhile with pneumo-bench monitor --port {url} (monitor and get attach as observers"
        + (f" at {observe}" if observe else "")
        + ")"
    )
    if live is not None:
        hints = live.how_to_reach() or [
            "it holds the boards until it ends (a command ends at Ctrl-C or when its work is done)"
        ]
        text = f"held by {live.who()}: " + "; ".join(hints)
        return Refusal(text + (watch if emulator else ""))
    if bridge:
        left = found[0] if found else None
        if left is not None and left.released is not None:
            clears = left.released + hold_s
            wait = clears - time.time()
            if wait > 0:
                at = time.strftime("%H:%M:%S", time.localtime(clears))
                return Refusal(
                    f"{left.program} (pid {left.pid}) let the bridge go "
                    f"{time.time() - left.released:.1f} s ago; the emulator frees it {hold_s:g} s "
                    f"after the last frame of its link, at {at}",
                    wait_s=wait,
                )
        return Refusal(
            "another host holds the bridge (the emulator answered OTHER_HOST; no program of this machine "
            f"says it holds it): its hold clears {hold_s:g} s after its last frame, or at once when its TCP "
            "connection closes" + (watch if emulator else "")
        )
    return Refusal(
        "another program has it open (no pneumo-bench program of this user says it holds it): a serial "
        "port has one opener; watch through the owning program's MQTT bridge or dashboard instead"
    )
