"""The pty and TCP endpoints on their own (an echo in place of the bridge): raw mode, no EIO storm,
symlinks, backpressure without blocking, a link per TCP client, pacing and latency lower bounds."""

from __future__ import annotations

import asyncio
import os
import socket
import time
from pathlib import Path

import pytest
import serial

from emulator.endpoints import EndpointError, LinkOptions, PtyEndpoint, TcpEndpoint
from emulator.endpoints.pty import publish_symlink
from emulator.endpoints.tcp import TcpClientLink


class Echo:
    """Stands in for the bridge: records what the host sent and answers each chunk with it (a reply)."""

    def __init__(self) -> None:
        self.received = bytearray()
        self.endpoint: PtyEndpoint | None = None

    def __call__(self, data: bytes) -> None:
        self.received += data
        assert self.endpoint is not None
        self.endpoint.send([data], [False])


def _read_exactly(fd: int, n: int, timeout_s: float = 5.0) -> bytes:
    out = bytearray()
    deadline = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < deadline:
        try:
            out += os.read(fd, n - len(out))
        except BlockingIOError:
            time.sleep(0.001)
    return bytes(out)


async def test_pty_slave_is_raw_for_clients_that_do_not_set_it() -> None:
    echo = Echo()
    pty = PtyEndpoint(echo, LinkOptions())
    echo.endpoint = pty
    pty.open()
    try:
        every_byte = bytes(range(256))  # CR, LF, XON/XOFF, ^C, ^D... must all pass untouched both ways

        def client() -> bytes:
            fd = os.open(pty.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)  # no termios calls at all
            try:
                os.write(fd, every_byte)
                return _read_exactly(fd, len(every_byte))
            finally:
                os.close(fd)

        assert await asyncio.to_thread(client) == every_byte
        assert bytes(echo.received) == every_byte
    finally:
        pty.close()


async def test_no_read_storm_without_a_client_and_after_one_left(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = 0
    original = PtyEndpoint._read_some

    def counting(self: PtyEndpoint) -> bytes:
        nonlocal calls
        calls += 1
        return original(self)

    monkeypatch.setattr(PtyEndpoint, "_read_some", counting)
    pty = PtyEndpoint(Echo(), LinkOptions())
    pty.open()
    try:
        await asyncio.sleep(0.2)
        assert calls == 0  # without the emulator's own slave fd this is ~30,000 EIO wake-ups
        await asyncio.to_thread(lambda: serial.Serial(pty.path).close())
        await asyncio.sleep(0.2)
        assert calls == 0
    finally:
        pty.close()


async def test_symlink_points_at_the_slave_and_is_removed_on_close(tmp_path: Path) -> None:
    link = tmp_path / "pneumo0"
    pty = PtyEndpoint(Echo(), LinkOptions(), str(link))
    pty.open()
    assert os.readlink(link) == pty.path and pty.url == str(link)
    pty.close()
    assert not os.path.lexists(link)


def test_symlink_never_replaces_a_regular_file(tmp_path: Path) -> None:
    path = tmp_path / "precious"
    path.write_text("data")
    with pytest.raises(EndpointError, match="exists and is not a symlink"):
        publish_symlink("/dev/pts/0", str(path))
    assert path.read_text() == "data"


async def test_a_host_that_stops_reading_costs_telemetry_not_time() -> None:
    pty = PtyEndpoint(Echo(), LinkOptions(telemetry_limit_bytes=4096, reply_limit_bytes=8192))
    pty.open()
    try:
        frame = bytes(range(1, 61)) + b"\x00"
        dropped = 0
        for _ in range(5000):  # ~300 KB, far beyond the pty's buffer: nobody reads
            dropped += pty.send([frame], [True])
        assert dropped > 0
        assert dropped == pty.outbox.telemetry_dropped
        assert pty.outbox.pending_bytes <= 4096
        assert pty.bytes_out + pty.outbox.pending_bytes + dropped * len(frame) == 5000 * len(frame)
        # replies still get through the backlog up to their own, larger limit
        assert pty.send([b"reply\x00"], [False]) == 0
        assert pty.outbox.replies_dropped == 0
    finally:
        pty.close()


async def test_tcp_serves_every_client_on_a_link_of_its_own_and_counts_them() -> None:
    received: list[tuple[str, bytes]] = []
    gone: list[str] = []

    def echo(link: TcpClientLink, data: bytes) -> None:  # each client's bytes come back on its own link
        received.append((link.name, data))
        link.send([data], [False])

    tcp = TcpEndpoint(echo, LinkOptions(), port=0)
    tcp.on_client_gone = lambda link: gone.append(link.name)
    tcp.open()
    try:
        assert tcp.url == f"socket://127.0.0.1:{tcp.port}"

        def session(payload: bytes) -> bytes:
            port = serial.serial_for_url(tcp.url, timeout=2)
            try:
                port.write(payload)
                return port.read(len(payload))
            finally:
                port.close()

        assert await asyncio.to_thread(session, b"first") == b"first"
        first = await asyncio.to_thread(socket.create_connection, ("127.0.0.1", tcp.port))
        second = await asyncio.to_thread(socket.create_connection, ("127.0.0.1", tcp.port))
        for sock, payload in ((first, b"one"), (second, b"two")):  # both connected at once, both served
            sock.settimeout(2)
            await asyncio.to_thread(sock.sendall, payload)
            assert await asyncio.to_thread(sock.recv, 64) == payload
        assert len(tcp.clients) == 2 and tcp.clients_served == 3
        assert len({name for name, _ in received}) == 3  # three links, one per client
        first.close()
        second.close()
        for _ in range(100):
            if len(gone) == 3:
                break
            await asyncio.sleep(0.01)
        assert len(gone) == 3 and tcp.clients == ()
    finally:
        tcp.close()


async def test_tcp_port_in_use_is_a_clear_error() -> None:
    holder = socket.create_server(("127.0.0.1", 0))
    port = holder.getsockname()[1]
    try:
        tcp = TcpEndpoint(lambda link, data: None, LinkOptions(), port=port)
        with pytest.raises(EndpointError, match=f"cannot listen on 127.0.0.1:{port}"):
            tcp.open()
    finally:
        holder.close()


async def test_pacing_holds_bytes_to_the_baud_rate_and_latency_delays_them() -> None:
    # lower bounds only: a loaded machine can make delivery later, never earlier
    echo = Echo()
    pty = PtyEndpoint(echo, LinkOptions(baud=9600, latency_s=0.05))
    echo.endpoint = pty
    pty.open()
    try:
        frames = [bytes([1 + i] * 47) + b"\x00" for i in range(10)]  # 480 bytes = 0.5 s at 9600 baud

        def client() -> tuple[float, float, bytes]:
            port = serial.Serial(pty.path, timeout=3)
            try:
                start = time.monotonic()
                asyncio.run_coroutine_threadsafe(_send_later(pty, frames), loop).result()
                first = port.read(48)
                first_at = time.monotonic() - start
                rest = port.read(432)
                return first_at, time.monotonic() - start, first + rest
            finally:
                port.close()

        loop = asyncio.get_running_loop()
        first_at, all_at, data = await asyncio.to_thread(client)
        assert data == b"".join(frames)
        assert first_at >= 0.05 + 48 * 10 / 9600 - 0.002
        assert all_at >= 0.05 + 480 * 10 / 9600 - 0.002
    finally:
        pty.close()


async def _send_later(pty: PtyEndpoint, frames: list[bytes]) -> None:
    pty.send(frames, [True] * len(frames))


async def test_full_drop_rate_loses_every_byte_from_the_host() -> None:
    echo = Echo()
    pty = PtyEndpoint(echo, LinkOptions(seed=3))
    echo.endpoint = pty
    pty.open()
    pty.set_faults(1_000_000, 0, 0)
    try:

        def client() -> None:
            fd = os.open(pty.path, os.O_RDWR | os.O_NOCTTY)
            os.write(fd, b"abc")
            os.close(fd)

        await asyncio.to_thread(client)
        await asyncio.sleep(0.1)
        assert pty.bytes_in == 3 and echo.received == b""
        assert pty.fault_counts == (3, 0)
    finally:
        pty.close()
