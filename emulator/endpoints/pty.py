"""The pseudo-terminal endpoint: the host opens the slave (or a stable symlink to it) as a serial port.

Two pty traps shape it (docs: /work/shared/notes/serial-and-pty.md):

1. With no process holding the slave open, the master polls readable forever and every read raises EIO
   (an asyncio reader fired ~30,000 times in 200 ms). The emulator therefore keeps its *own* fd on the
   slave, opened with O_NOCTTY (so the pty never becomes the emulator's controlling terminal), for its
   whole life: clients can then come and go without the master noticing.
2. A fresh slave is in cooked mode (echo, canonical input, CR/LF translation, XON/XOFF swallowing
   0x11/0x13). pyserial makes the port raw when it opens it, other tools do not, so the emulator sets the
   slave raw itself (``tty.setraw``).

A pty has no baud rate; byte pacing and latency come from the :class:`~emulator.endpoints.link.Link`.
Its URL is ``pty://`` (``pty:///tmp/pneumo0`` publishes the slave as that symlink).
"""

from __future__ import annotations

import logging
import os
import tty
import urllib.parse

from emulator.endpoints.errors import EndpointError
from emulator.endpoints.link import READ_CHUNK_BYTES, BytesSink, Link, LinkBytes, LinkOptions
from emulator.endpoints.registry import register

log = logging.getLogger(__name__)


@register("pty")
class PtyEndpoint(Link):
    """A pty whose slave path (``path``) the host opens; optionally published as the symlink ``link``."""

    on_client_gone = None  # the emulator holds the slave: the master never sees a host leave
    on_baud_change = None  # a pty has no baud rate (attribute kept for the Endpoint interface)

    def __init__(self, on_bytes: BytesSink, options: LinkOptions, link_path: str | None = None) -> None:
        super().__init__("pty", on_bytes, options)
        self._link_path = link_path
        self._master: int | None = None
        self._slave: int | None = None
        self.path: str = ""
        self.link: str | None = None
        self._error_logged = False

    @classmethod
    def from_url(
        cls, url: urllib.parse.SplitResult, on_bytes: LinkBytes, options: LinkOptions
    ) -> PtyEndpoint:
        """``pty://`` (no symlink) or ``pty:///path/to/link``; the pty is the one link its bytes come on."""
        link_path = url.netloc + url.path
        endpoint = cls(lambda data: on_bytes(endpoint, data), options, link_path or None)
        return endpoint

    @classmethod
    def check_url(cls, url: urllib.parse.SplitResult) -> None:
        """Any path is a possible symlink (publishing it checks it)."""

    def open(self) -> None:
        """Create the pty, hold the slave open (O_NOCTTY), make it raw, publish the symlink."""
        try:
            master, first_slave = os.openpty()
        except OSError as error:
            raise EndpointError(f"pty: cannot open a pseudo-terminal: {error.strerror}") from error
        try:
            self.path = os.ttyname(first_slave)
            slave = os.open(self.path, os.O_RDWR | os.O_NOCTTY)
        finally:
            os.close(first_slave)
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        if self._link_path is not None:
            try:
                publish_symlink(self.path, self._link_path)
            except EndpointError:
                self.close()
                raise
            self.link = self._link_path
        self._attach(master)

    def close(self) -> None:
        """Take the pty off the loop, close both ends, remove the symlink if it is still ours."""
        self._detach()
        if self.link is not None:
            remove_symlink(self.path, self.link)
            self.link = None
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None

    @property
    def url(self) -> str:
        """What a host passes to pyserial: the symlink if there is one, else the slave path."""
        return self.link or self.path

    @property
    def device(self) -> str:
        """The slave's path (what ``--json`` announces as ``pty``)."""
        return self.path

    @property
    def pending_bytes(self) -> int:
        """Bytes queued for the host and not yet taken by the kernel."""
        return self.outbox.pending_bytes

    def _read_some(self) -> bytes:
        assert self._master is not None
        return os.read(self._master, READ_CHUNK_BYTES)

    def _write_some(self, data: bytearray) -> int:
        assert self._master is not None
        return os.write(self._master, data)

    def _peer_gone(self, reason: str) -> None:
        # Cannot happen while the emulator holds the slave; if it does, say so (once) and keep the pty.
        if not self._error_logged:
            log.error("pty %s: %s", self.path, reason)
            self._error_logged = True


def publish_symlink(target: str, link_path: str) -> None:
    """Point ``link_path`` at ``target`` atomically; refuse to replace anything but a symlink."""
    if os.path.lexists(link_path) and not os.path.islink(link_path):
        raise EndpointError(f"--link {link_path}: the path exists and is not a symlink; not replacing it")
    if os.path.islink(link_path):
        log.warning("--link %s: replacing the existing symlink to %s", link_path, os.readlink(link_path))
    temporary = f"{link_path}.{os.getpid()}.tmp"
    try:
        os.symlink(target, temporary)
        os.replace(temporary, link_path)
    except OSError as error:
        if os.path.islink(temporary):
            os.unlink(temporary)
        raise EndpointError(f"--link {link_path}: cannot create the symlink: {error.strerror}") from error


def remove_symlink(target: str, link_path: str) -> None:
    """Remove ``link_path`` if it is still a symlink to ``target`` (another emulator may have taken it)."""
    try:
        if os.path.islink(link_path) and os.readlink(link_path) == target:
            os.unlink(link_path)
    except OSError as error:
        log.warning("--link %s: cannot remove the symlink: %s", link_path, error.strerror)
