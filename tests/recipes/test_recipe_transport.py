"""docs/architecture.md, "Add a transport": one new module in emulator/endpoints/ of a copy of the packages
(here a Unix-domain socket, ``unix:///path``), and nothing else; the copy's emulator, started as a process
with ``--listen unix://...``, announces it under its scheme and serves the bridge and a board over it to a
host that speaks the protocol."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TRANSPORT = textwrap.dedent(
    '''
    """A Unix-domain socket endpoint, ``unix:///path/to/socket``: one client at a time."""

    from __future__ import annotations

    import asyncio
    import os
    import socket

    from emulator.endpoints.errors import EndpointError
    from emulator.endpoints.link import READ_CHUNK_BYTES, Link
    from emulator.endpoints.registry import register


    @register("unix")
    class UnixEndpoint(Link):
        on_client_gone = None
        on_baud_change = None
        link = None

        @classmethod
        def check_url(cls, url):
            if not url.path:
                raise EndpointError(f"{url.geturl()!r}: give the socket's path")

        @classmethod
        def from_url(cls, url, on_bytes, options):
            endpoint = cls("unix", lambda data: on_bytes(endpoint, data), options)
            endpoint.path = url.path
            return endpoint

        def open(self):
            self._client = None
            self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self._server.bind(self.path)
            self._server.listen(1)
            self._server.setblocking(False)
            asyncio.get_running_loop().add_reader(self._server.fileno(), self._accept)

        def _accept(self):
            client, _ = self._server.accept()
            if self._client is not None:
                client.close()
                return
            client.setblocking(False)
            self._client = client
            self._attach(client.fileno())

        def close(self):
            self._peer_gone("closed")
            asyncio.get_running_loop().remove_reader(self._server.fileno())
            self._server.close()
            os.unlink(self.path)

        @property
        def url(self):
            return "unix://" + self.path

        device = url

        @property
        def pending_bytes(self):
            return self.outbox.pending_bytes

        def _read_some(self):
            return self._client.recv(READ_CHUNK_BYTES)

        def _write_some(self, data):
            return self._client.send(data)

        def _peer_gone(self, reason):
            self._detach()
            if self._client is not None:
                self._client.close()
                self._client = None
    '''
)

HOST = textwrap.dedent(
    """
    import json, socket, subprocess, sys
    from bench.launcher import emulator_argv
    from protocol.codec import Decoder, encode
    from protocol.constants import BRIDGE_ADDRESS
    from protocol.messages import IdentifyReply, IdentifyRequest

    path = sys.argv[1]
    listen = ("--listen", "unix://" + path)
    argv = emulator_argv(plant="linear", boards=2, seed=0, speed="max", extra_args=listen)
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    try:
        info = json.loads(process.stdout.readline())
        assert info["unix"] == "unix://" + path, info
        host = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        host.connect(path)
        host.settimeout(10)
        decoder, replies = Decoder(), []
        for seq, address in enumerate((BRIDGE_ADDRESS, 0x10, 0x11), start=1):
            host.sendall(encode(IdentifyRequest(address, seq)))
            while len(replies) < seq:
                replies += [m for m in decoder.feed(host.recv(4096)) if isinstance(m, IdentifyReply)]
        assert [r.address for r in replies] == [BRIDGE_ADDRESS, 0x10, 0x11], replies
        host.close()
    finally:
        process.terminate()
        process.wait(timeout=10)
    print("ok")
    """
)


def test_a_new_transport_is_one_module(tmp_path: Path) -> None:
    for package in ("protocol", "emulator", "bench"):
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    module = tmp_path / "emulator" / "endpoints" / "unix.py"
    assert not module.exists()
    module.write_text(TRANSPORT)
    done = subprocess.run(
        [sys.executable, "-c", HOST, str(tmp_path / "emu.sock")],
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-3000:]
    assert not (tmp_path / "emu.sock").exists()  # the endpoint's close ran on SIGTERM
