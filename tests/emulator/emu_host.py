"""Helpers of the emulator tests: a host client written with PLAIN pyserial and the protocol codec
(not the bench's client), and helpers that start the emulator as a subprocess or in-process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import serial

from protocol.codec import Decoder, FrameError, encode
from protocol.constants import BRIDGE_ADDRESS
from protocol.messages import (
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    KeepAlive,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name, device_kind_for_address

REPO_ROOT = Path(__file__).resolve().parents[2]
REPLY_TIMEOUT_S = 5.0
"""Generous: the machine is shared; a reply normally comes in well under a millisecond."""
START_TIMEOUT_S = 30.0


def register(name: str, address: int) -> int:
    """The register address of ``name`` on the device at ``address``."""
    kind = device_kind_for_address(address)
    assert kind is not None, f"no device kind at {address:#04x}"
    return by_name(name, kind).address


class HostClient:
    """A minimal host: pyserial for the bytes, protocol.encode / protocol.Decoder for the frames."""

    def __init__(self, url: str) -> None:
        self.port = serial.serial_for_url(url, baudrate=115200, timeout=0.05)
        self.decoder = Decoder()
        self.telemetry: list[Telemetry] = []
        self.frame_errors: list[FrameError] = []
        self._pending: list[Any] = []
        self._seq = 0
        self.port.write(b"\x00")  # flush the device's partial frame, if any (a lone 0x00 is ignored)

    def close(self) -> None:
        self.port.close()

    def __enter__(self) -> HostClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def next_seq(self) -> int:
        self._seq = (self._seq + 1) % 256
        return self._seq

    def send(self, message: Any) -> None:
        self.port.write(encode(message))

    def pump(self) -> None:
        """Read what is there and sort it: telemetry, frame errors, other messages."""
        data = self.port.read(max(1, self.port.in_waiting))
        for event in self.decoder.feed(data):
            if isinstance(event, FrameError):
                self.frame_errors.append(event)
            elif isinstance(event, Telemetry):
                self.telemetry.append(event)
            else:
                self._pending.append(event)

    @property
    def pending(self) -> list[Any]:
        """Replies received and not yet claimed by :meth:`await_reply`."""
        return self._pending

    def await_reply(self, message: Any, timeout_s: float = REPLY_TIMEOUT_S) -> Any:
        """The reply with ``message``'s address and sequence number (already sent)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for index, event in enumerate(self._pending):
                if event.seq == message.seq and event.address == message.address:
                    return self._pending.pop(index)
            self.pump()
        raise TimeoutError(f"no reply to {message!r} within {timeout_s} s")

    def request(self, message: Any, timeout_s: float = REPLY_TIMEOUT_S) -> Any:
        """Send ``message`` and return its reply."""
        self.send(message)
        return self.await_reply(message, timeout_s)

    def identify(self, address: int) -> IdentifyReply:
        reply = self.request(IdentifyRequest(address=address, seq=self.next_seq()))
        assert isinstance(reply, IdentifyReply), reply
        return reply

    def read(self, address: int, *names: str) -> dict[str, int]:
        regs = [register(name, address) for name in names]
        reply = self.request(ReadRequest(address=address, seq=self.next_seq(), registers=regs))
        assert isinstance(reply, ReadReply), reply
        values = reply.as_dict()
        return {name: values[reg] for name, reg in zip(names, regs, strict=True)}

    def read1(self, address: int, name: str) -> int:
        return self.read(address, name)[name]

    def write(self, address: int, **values: int) -> WriteReply | ErrorReply:
        pairs = [(register(name, address), value) for name, value in values.items()]
        reply = self.request(WriteRequest(address=address, seq=self.next_seq(), writes=pairs))
        assert isinstance(reply, WriteReply | ErrorReply), reply
        return reply

    def write_ok(self, address: int, **values: int) -> WriteReply:
        reply = self.write(address, **values)
        assert isinstance(reply, WriteReply), reply
        return reply

    def sync_write(self, at_tick: int, entries: list[tuple[int, str, int]]) -> Any:
        writes = [(board, register(name, board), value) for board, name, value in entries]
        return self.request(SyncWrite(address=0, seq=self.next_seq(), at_tick=at_tick, writes=writes))

    def stream(self, period_ticks: int, boards: list[int]) -> Any:
        message = StreamConfig(
            address=BRIDGE_ADDRESS, seq=self.next_seq(), period_ticks=period_ticks, boards=boards
        )
        return self.request(message)

    def grant(self, ticks: int) -> None:
        """Lockstep: grant ``ticks`` more device ticks (CREDIT_TICKS; a grant feeds no board)."""
        self.write_ok(BRIDGE_ADDRESS, CREDIT_TICKS=ticks)

    def keepalive(self, boards: list[int]) -> WriteReply | ErrorReply:
        """Feed the host watchdog of ``boards`` (KeepAlive)."""
        reply = self.request(KeepAlive(address=BRIDGE_ADDRESS, seq=self.next_seq(), boards=tuple(boards)))
        assert isinstance(reply, WriteReply | ErrorReply), reply
        return reply

    def wait_telemetry(self, count: int, timeout_s: float = REPLY_TIMEOUT_S) -> list[Telemetry]:
        deadline = time.monotonic() + timeout_s
        while len(self.telemetry) < count and time.monotonic() < deadline:
            self.pump()
        if len(self.telemetry) < count:
            raise TimeoutError(f"{len(self.telemetry)} of {count} telemetry frames within {timeout_s} s")
        return self.telemetry

    def wait_tick(self, address: int, tick: int, timeout_s: float = REPLY_TIMEOUT_S) -> int:
        """Poll the bridge's TICK until it reaches ``tick``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            now = self.read1(address, "TICK")
            if now >= tick:
                return now
            time.sleep(0.005)
        raise TimeoutError(f"TICK did not reach {tick} within {timeout_s} s")


class EmulatorProcess:
    """``python -m emulator ... --json`` as a subprocess; ``info`` is its JSON line."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH")]))
        # stderr goes to a file: a pipe nobody drains would eventually block the emulator's logging
        self._stderr = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 - closed in terminate()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "emulator", "--json", "--log-level", "INFO", *args],
            cwd=REPO_ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            text=True,
        )
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            self.process.wait(timeout=START_TIMEOUT_S)
            raise RuntimeError(f"emulator did not start (rc {self.process.returncode}): {self.stderr()}")
        self.info: dict[str, Any] = json.loads(line)

    def stderr(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read()

    def terminate(self, timeout_s: float = 10.0) -> tuple[int, str]:
        """SIGTERM; return (exit code, stderr)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        self.process.communicate(timeout=timeout_s)
        text = self.stderr()
        self._stderr.close()
        return self.process.returncode, text
