"""What the README and docs tests need to run commands as a user does and to see what they do: the commands
of a markdown file's ``sh`` blocks, a process whose output is read while it runs, an MQTT subscriber of the
test's own, a mosquitto broker (plain or TLS with a CA and a user of the test's own), and a dashboard page
fetched from the URL a command printed."""

from __future__ import annotations

import asyncio
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest

SIGINT_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class Command:
    """One command of a markdown ``sh`` block: its file, section, block number and text (comments dropped,
    continuation lines joined); ``background`` for a command ending with ``&``."""

    source: str
    section: str
    block: int
    text: str
    background: bool = False


def markdown_commands(text: str, source: str) -> list[Command]:
    """The commands of the ``sh`` blocks of ``text``, in order."""
    commands: list[Command] = []
    section, block, in_block, pending = "", 0, False, ""
    for line in text.splitlines():
        if not in_block and line.startswith("## "):
            section = line[3:].strip()
        if line.strip() == "```sh":
            in_block, block = True, block + 1
            continue
        if in_block and line.strip().startswith("```"):
            in_block = False
            continue
        if not in_block:
            continue
        code = re.sub(r"\s+#\s.*$", "", line).rstrip()
        if not code or code.lstrip().startswith("#"):
            continue
        if code.endswith("\\"):
            pending += code[:-1].strip() + " "
            continue
        whole = (pending + code).strip()
        pending = ""
        background = whole.endswith("&") and not whole.endswith("&&")
        commands.append(Command(source, section, block, whole.rstrip("&").strip(), background))
    return commands


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def port_is_free(port: int) -> bool:
    with socket.socket() as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def needs_shell(command: str) -> bool:
    """Pipes, redirections, ``&&`` or a leading ``VAR=value`` need a shell; anything else runs directly."""
    return any(token in command for token in ("&&", "|", ">")) or re.match(r"^\w+=\S*\s", command) is not None


class Watched:
    """A command's process whose stdout and stderr are collected line by line while it runs."""

    def __init__(self, command: str, cwd: Path, env: dict[str, str]) -> None:
        self.command = command
        shell = needs_shell(command)
        self.process = subprocess.Popen(
            command if shell else shlex.split(command),
            shell=shell,
            executable="/bin/bash" if shell else None,
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [
            threading.Thread(target=self._read, args=(self.process.stdout, self.out), daemon=True),
            threading.Thread(target=self._read, args=(self.process.stderr, self.err), daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    @staticmethod
    def _read(stream: object, into: list[str]) -> None:
        for line in stream:  # type: ignore[attr-defined]
            into.append(line)

    @property
    def stdout(self) -> str:
        return "".join(self.out)

    @property
    def stderr(self) -> str:
        return "".join(self.err)

    def wait_for(self, condition: Callable[[Watched], bool], timeout_s: float, what: str) -> None:
        """Poll ``condition`` until it holds; fail (and kill the process) when the process ends first or
        ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while not condition(self):
            if self.process.poll() is not None:
                self.finish()
                pytest.fail(
                    f"{self.command!r} ended ({self.process.returncode}) before {what}:\n{self.tail()}"
                )
            if time.monotonic() > deadline:
                self.kill()
                pytest.fail(f"{self.command!r}: no {what} within {timeout_s:g} s:\n{self.tail()}")
            time.sleep(0.1)

    def interrupt(self, timeout_s: float = SIGINT_TIMEOUT_S) -> int:
        """SIGINT (as Ctrl-C sends it to the command), then its exit code once it ended."""
        if self.process.poll() is None:
            os.kill(self.process.pid, signal.SIGINT)
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"{self.command!r} did not stop within {timeout_s:g} s of SIGINT:\n{self.tail()}")
        self.finish()
        return int(self.process.returncode)

    def finish(self, timeout_s: float = 1200.0) -> int:
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"{self.command!r} did not end within {timeout_s:g} s:\n{self.tail()}")
        for reader in self._readers:
            reader.join(timeout=10)
        return int(self.process.returncode)

    def kill(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()

    def tail(self, chars: int = 3000) -> str:
        return (self.stderr[-chars:] + "\n" + self.stdout[-1000:]).strip()


# --- the dashboard ---------------------------------------------------------------------------------------
PAGE_URL = re.compile(r"https?://[^\s]+\?token=[A-Za-z0-9_\-]+")


def page_url(watched: Watched) -> str | None:
    match = PAGE_URL.search(watched.stderr + watched.stdout)
    return None if match is None else match.group(0)


def serves_its_page(watched: Watched) -> bool:
    """True once the command printed its page's URL and the page answers with the dashboard."""
    url = page_url(watched)
    if url is None:
        return False
    import http.cookiejar

    opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(http.cookiejar.CookieJar()))
    try:  # the token URL sets the session cookie and redirects to the page, as in a browser
        with opener.open(url, timeout=5) as response:
            body = response.read().decode()
    except OSError:
        return False
    return response.status == 200 and "<title>pneumo-bench dashboard" in body


# --- MQTT -----------------------------------------------------------------------------------------------
@dataclass
class Subscriber:
    """A subscriber of the test's own on a broker (aiomqtt on a thread): every message of ``topics``."""

    host: str
    port: int
    topics: Sequence[str]
    ca: Path | None = None
    username: str | None = None
    password: str | None = None
    messages: list[tuple[str, bytes]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()
        if not self._ready.wait(15) and self._error is None:
            raise RuntimeError("the test's MQTT subscriber did not connect")
        if self._error is not None:
            raise self._error

    async def _run(self) -> None:
        import aiomqtt

        tls = aiomqtt.TLSParameters(ca_certs=str(self.ca)) if self.ca else None
        try:
            async with aiomqtt.Client(
                self.host, self.port, username=self.username, password=self.password, tls_params=tls
            ) as client:
                for topic in self.topics:
                    await client.subscribe(topic)
                self._ready.set()
                while not self._stop.is_set():
                    try:
                        async with asyncio.timeout(0.2):
                            message = await anext(aiter(client.messages))
                    except TimeoutError:
                        continue
                    self.messages.append((str(message.topic), bytes(message.payload)))  # type: ignore[arg-type]
        except BaseException as exc:
            self._error = exc
            self._ready.set()

    def seen(self, *fragments: str, since: int = 0) -> bool:
        """True when one message from the ``since``-th on holds every fragment (in its topic or payload)."""
        fresh = self.messages[since:]
        return any(all(f in topic or f.encode() in payload for f in fragments) for topic, payload in fresh)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)


@contextmanager
def mosquitto(
    folder: Path, *, tls: bool = False, users: dict[str, str] | None = None
) -> Iterator[dict[str, object]]:
    """A mosquitto broker on a free loopback port: plain and anonymous, or TLS (a CA and a server
    certificate for 127.0.0.1 made here) with password users. Yields host, port and, for TLS, the CA."""
    binary = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    folder.mkdir(parents=True, exist_ok=True)
    port = free_port()
    lines = [f"listener {port} 127.0.0.1", "persistence false"]
    if os.geteuid() == 0:  # as root, mosquitto drops to its own user, which may not read the test's folder
        lines.append("user root")
    info: dict[str, object] = {"host": "127.0.0.1", "port": port}
    if users:
        passwords = folder / "passwords"
        passwords.write_text("")
        for user, password in users.items():
            tool = shutil.which("mosquitto_passwd") or "mosquitto_passwd"
            subprocess.run([tool, "-b", str(passwords), user, password], check=True, capture_output=True)
        lines += ["allow_anonymous false", f"password_file {passwords}"]
    else:
        lines.append("allow_anonymous true")
    if tls:
        ca, cert, key = _certificates(folder)
        lines += [f"cafile {ca}", f"certfile {cert}", f"keyfile {key}"]
        info["ca"] = ca
    config = folder / "mosquitto.conf"
    config.write_text("\n".join(lines) + "\n")
    process = subprocess.Popen([binary, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 10
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            if process.poll() is not None or time.monotonic() > deadline:
                process.kill()
                raise RuntimeError(f"mosquitto did not start: {process.communicate()[1][-2000:]!r}") from None
            time.sleep(0.05)
    try:
        yield info
    finally:
        process.terminate()
        process.wait(timeout=10)


def _certificates(folder: Path) -> tuple[Path, Path, Path]:
    """A CA and a server certificate for 127.0.0.1 signed by it (openssl, as a lab sets one up)."""
    ca_key, ca, key, csr, cert = (
        folder / n for n in ("ca.key", "ca.pem", "server.key", "server.csr", "server.pem")
    )
    ext = folder / "san.cnf"
    ext.write_text("subjectAltName = IP:127.0.0.1\n")

    def openssl(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True)

    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(ca_key), "-out", str(ca),
            "-days", "2", "-subj", "/CN=pneumo-hil test CA")  # fmt: skip
    openssl(
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        str(key),
        "-out",
        str(csr),
        "-subj",
        "/CN=127.0.0.1",
    )
    openssl("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
            "-out", str(cert), "-days", "2", "-extfile", str(ext))  # fmt: skip
    return ca, cert, key
