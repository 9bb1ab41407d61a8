"""The RFC 2217 endpoint: serial over TCP with the line's settings (baud, DTR/RTS, break) carried in Telnet.

RFC 2217 is what Windows COM-port redirectors and many serial tools speak, so a lab without ptys reaches
the emulator with its own tools; pyserial opens it as ``rfc2217://127.0.0.1:PORT``. Its listen URL is
the same (``--listen rfc2217://127.0.0.1:0``; port 0 = any free port). It is the TCP endpoint
(:mod:`emulator.endpoints.tcp`: every client a link of its own, the one that commands holding the bridge
and the others observing, as the arbiter decides) whose sockets carry Telnet: each client has its own
server-side state machine of pyserial's (``serial.rfc2217.PortManager``) and its own line settings, which
parses that host's options and answers them; the frames' 0xFF bytes are doubled on the way out and
undoubled on the way in.

What each line setting does on the emulator (docs/architecture.md, "The RFC 2217 endpoint"):

- **baud**: answered with the rate set; when the emulator paces bytes (``--baud``) that client's link paces
  at the new rate from then on, as a UART reprogrammed by its host. The bridge's BAUD register shows the
  rate of a client that may command (it holds the bridge, or nobody does); an observer's rate is its own
  line's only. An unpaced emulator stays unpaced (a pty's behaviour): the rate never garbles bytes.
- **data bits, parity, stop bits**: 8N1 only (the frames are 8-bit bytes); any other value is answered
  with the current one, which pyserial's client reports as "remote rejected value".
- **DTR, RTS**: answered, logged and kept in :attr:`LineState.dtr` / :attr:`LineState.rts`; they reach no
  board (the emulated bridge has no reset line on DTR, unlike an Arduino's auto-reset), so pyserial
  asserting DTR and RTS when it opens the port disturbs nothing.
- **break**: a UART reads a break as one 0x00 byte with a framing error, so the client's bytes carry one
  0x00: the frame delimiter (docs/protocol.md), which ends that client's partial frame (a lone one claims
  nothing); counted in :attr:`LineState.breaks`.
- **flow control, purge**: answered and logged; the emulator's link never holds the host back and its
  queue holds whole frames, so neither changes what flows.
- **modem lines**: CTS, DSR and CD on (the adapter is powered, the board ready), RI off.
"""

from __future__ import annotations

import logging
import socket
from typing import Any

from serial import rfc2217

from emulator.endpoints.link import LinkBytes, LinkOptions
from emulator.endpoints.pacing import LinePacer
from emulator.endpoints.registry import register
from emulator.endpoints.tcp import TcpClientLink, TcpEndpoint
from protocol.constants import DEFAULT_BAUD

TELNET_IAC = b"\xff"
"""Telnet's "interpret as command" byte: a data byte of that value is sent twice."""

BREAK_BYTE = b"\x00"
"""What a UART's receiver reads when the line is held in break."""

log = logging.getLogger(__name__)


class LineState:
    """The serial line's settings as the RFC 2217 host sets them (the "port" pyserial's PortManager drives).

    ``PortManager`` assigns these attributes and reads them back to answer; a setter that raises
    ``ValueError`` makes it answer with the value kept.
    """

    def __init__(self, link: Rfc2217ClientLink, baudrate: int) -> None:
        self._link = link
        self._baudrate = baudrate
        self.dtr = False
        self.rts = False
        self.breaks = 0
        """Breaks the host sent (each read as one 0x00 in its bytes)."""
        self._break = False
        self.xonxoff = False
        self.rtscts = False
        self.cts = self.dsr = self.cd = True
        self.ri = False

    def __setattr__(self, name: str, value: Any) -> None:
        reported = name in ("dtr", "rts", "xonxoff", "rtscts") and name in self.__dict__
        if reported and value != getattr(self, name):
            log.info("rfc2217: %s %s (no effect on the boards)", name.upper(), "on" if value else "off")
        object.__setattr__(self, name, value)

    @property
    def baudrate(self) -> int:
        """The bit rate the host set."""
        return self._baudrate

    @baudrate.setter
    def baudrate(self, baud: int) -> None:
        if not 0 < baud < 2**32:
            raise ValueError(f"baud rate {baud} out of range")
        if baud != self._baudrate:
            log.info("rfc2217: baud rate %d", baud)
        self._baudrate = baud
        self._link.baud_changed(baud)

    @property
    def bytesize(self) -> int:
        return 8

    @bytesize.setter
    def bytesize(self, value: int) -> None:
        if value != 8:
            raise ValueError(f"{value} data bits: the frames are 8-bit bytes (8N1 only)")

    @property
    def parity(self) -> str:
        return "N"

    @parity.setter
    def parity(self, value: str) -> None:
        if value != "N":
            raise ValueError(f"parity {value}: 8N1 only")

    @property
    def stopbits(self) -> float:
        return 1

    @stopbits.setter
    def stopbits(self, value: float) -> None:
        if value != 1:
            raise ValueError(f"{value} stop bits: 8N1 only")

    @property
    def break_condition(self) -> bool:
        return self._break

    @break_condition.setter
    def break_condition(self, on: bool) -> None:
        if on and not self._break:
            self.breaks += 1
            log.info("rfc2217: break (read as one 0x00; break %d)", self.breaks)
            self._link.line_break()
        self._break = bool(on)

    def reset_input_buffer(self) -> None:
        """A purge of what the board sent: the queue holds whole frames the host resynchronises on anyway."""

    def reset_output_buffer(self) -> None:
        """A purge of what the host sent: the bridge has taken every byte that arrived."""


class Rfc2217ClientLink(TcpClientLink):
    """One connected RFC 2217 client: Telnet in and out of the socket, frames in between."""

    def __init__(
        self,
        sock: socket.socket,
        endpoint: TcpEndpoint,
        peer: str,
        on_bytes: LinkBytes,
        options: LinkOptions,
    ) -> None:
        super().__init__(sock, endpoint, peer, on_bytes, options)
        self._options = options
        self._endpoint_ref = endpoint
        self._data = bytearray()
        self.line = LineState(self, options.baud or DEFAULT_BAUD)
        self._telnet = rfc2217.PortManager(self.line, _RawWriter(self))

    def _read_some(self) -> bytes:
        raw = super()._read_some()
        if not raw:
            return raw
        data = self._data
        for byte in self._telnet.filter(raw):
            data += byte
        if not data:
            raise BlockingIOError  # only Telnet: nothing for the bridge
        out = bytes(data)
        data.clear()
        return out

    def _to_wire(self, frame: bytes) -> bytes:
        return frame.replace(TELNET_IAC, TELNET_IAC + TELNET_IAC)

    def line_break(self) -> None:
        """The host held the line in break: one 0x00 in its bytes (in order with the data around it)."""
        self._data += BREAK_BYTE

    def baud_changed(self, baud: int) -> None:
        """Pace at the new rate if the link paces at all; tell the endpoint's listener (which decides whether
        the bridge takes the rate: the app asks the arbiter whether this client may command)."""
        if self._options.baud is not None:
            self._out_pacer = LinePacer(baud, self._options.latency_s)
            self._in_pacer = LinePacer(baud, self._options.latency_s)
        callback = self._endpoint_ref.on_baud_change
        if callback is not None:
            callback(self, baud)


class _RawWriter:
    """The ``connection`` PortManager writes its Telnet answers to: the link's carrier bytes."""

    def __init__(self, link: Rfc2217ClientLink) -> None:
        self._link = link

    def write(self, data: bytes) -> None:
        self._link._send_raw(bytes(data))


@register("rfc2217")
class Rfc2217Endpoint(TcpEndpoint):
    """An RFC 2217 listener (see the module doc); each of :attr:`clients` keeps its line in ``.line``."""

    client_link = Rfc2217ClientLink
    scheme = "rfc2217"

    @property
    def url(self) -> str:
        """The pyserial URL of this endpoint."""
        return f"rfc2217://{self.address}"
