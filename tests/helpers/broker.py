"""A real MQTT broker for the MQTT tests: mosquitto on a free loopback port (tests/mqtt/conftest.py makes
the fixtures; tests import Broker from here, since a module named conftest is one of several)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

MOSQUITTO_CANDIDATES = ("/usr/sbin/mosquitto", "/usr/local/sbin/mosquitto")
LOOPBACK = "127.0.0.1"
START_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 5.0
POLL_S = 0.02


def find_mosquitto() -> str | None:
    """Path of the mosquitto binary, or None."""
    found = shutil.which("mosquitto")
    if found:
        return found
    for candidate in MOSQUITTO_CANDIDATES:
        if os.access(candidate, os.X_OK):
            return candidate
    return None


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((LOOPBACK, 0))
        return int(sock.getsockname()[1])


def _accepts(port: int) -> bool:
    with contextlib.suppress(OSError), socket.create_connection((LOOPBACK, port), timeout=0.2):
        return True
    return False


class Broker:
    """A broker subprocess on ``127.0.0.1:port``; start, stop, kill and restart it on the same port."""

    def __init__(self, workdir: Path, port: int | None = None, users: dict[str, str] | None = None) -> None:
        self.workdir = workdir
        self.port = port if port is not None else free_port()
        self.mosquitto = find_mosquitto()
        self.users = dict(users or {})
        self.kind = "mosquitto"
        self.log_path = workdir / f"broker-{self.port}.log"
        self._process: subprocess.Popen[bytes] | None = None
        self.starts = 0

    @property
    def url(self) -> str:
        return f"mqtt://{LOOPBACK}:{self.port}"

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def _command(self) -> list[str]:
        if not self.mosquitto:
            pytest.fail(
                "no MQTT broker for the tests: install mosquitto (apt-get install mosquitto)", pytrace=False
            )
        config = self.workdir / f"mosquitto-{self.port}.conf"
        access = "allow_anonymous true\n"
        if self.users:
            passwords = self.workdir / f"passwords-{self.port}"
            passwords.write_text("")
            for user, password in self.users.items():
                tool = shutil.which("mosquitto_passwd") or "mosquitto_passwd"
                subprocess.run(
                    [tool, "-b", str(passwords), user, password],
                    check=True,
                    capture_output=True,
                )
            access = f"allow_anonymous false\npassword_file {passwords}\n"
        # as root, mosquitto drops to its own user, which may not read the test's folder (password file, log)
        stay = "user root\n" if os.geteuid() == 0 else ""
        config.write_text(
            f"listener {self.port} {LOOPBACK}\n" + stay + access + "persistence false\n"
            f"log_dest file {self.log_path}\n"
            "log_type error\nlog_type warning\nlog_type notice\nlog_type information\n"
        )
        return [self.mosquitto, "-c", str(config)]

    def start(self) -> None:
        if self.running:
            raise RuntimeError(f"broker on port {self.port} is already running")
        log = self.log_path.open("ab")
        self._process = subprocess.Popen(
            self._command(), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        )
        log.close()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not _accepts(self.port):
            if self._process.poll() is not None:
                raise RuntimeError(f"{self.kind} exited with {self._process.returncode}: {self.log_tail()}")
            if time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"{self.kind} did not listen on {self.port} in {START_TIMEOUT_S} s")
            time.sleep(POLL_S)
        self.starts += 1

    def stop(self) -> None:
        """SIGTERM, wait, SIGKILL if it does not go."""
        self._end(signal.SIGTERM)

    def kill(self) -> None:
        """SIGKILL: the broker dies at once, as in a crash (clients see their connection reset)."""
        self._end(signal.SIGKILL)

    def restart(self) -> None:
        """Start again on the same port (after :meth:`kill` or :meth:`stop`)."""
        if self.running:
            self.stop()
        self.start()

    def _end(self, sig: signal.Signals) -> None:
        process, self._process = self._process, None
        if process is None or process.poll() is not None:
            return
        process.send_signal(sig)
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=STOP_TIMEOUT_S)

    def log_tail(self, lines: int = 20) -> str:
        if not self.log_path.exists():
            return "(no log)"
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
