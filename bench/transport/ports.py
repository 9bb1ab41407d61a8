"""The ports a board may be behind: this machine's serial ports and the emulators running on it.

Serial ports come from pyserial's ``serial.tools.list_ports`` (USB-UARTs as ttyUSB/ttyACM on Linux), each
with its description, USB vendor:product id and serial number, and its stable ``/dev/serial/by-id`` name
(the same adapter keeps it across reboots and replugs, unlike ttyUSB0). The emulators are those running
now, by the link they announced (:func:`bench.launcher.running_emulators`): a pty is not a serial port to
the system, so ``list_ports`` never shows it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from serial.tools import list_ports as pyserial_ports  # this module's list_ports() lists more

from bench.launcher import running_emulators

BY_ID_DIR = Path("/dev/serial/by-id")
"""Where udev puts a stable name for each USB serial adapter."""

HINT_PORTS_MAX = 8
"""Most ports named in a "not found" message (``pneumo-bench ports`` lists them all)."""


@dataclass(frozen=True)
class SerialPort:
    """One serial port as the system lists it."""

    device: str
    description: str = ""
    hwid: str = ""
    vid: int | None = None
    pid: int | None = None
    serial_number: str | None = None
    by_id: tuple[str, ...] = ()

    @property
    def usb_id(self) -> str | None:
        """``vvvv:pppp`` (hex) for a USB device."""
        return None if self.vid is None or self.pid is None else f"{self.vid:04x}:{self.pid:04x}"

    def as_dict(self) -> dict[str, Any]:
        return {
            "device": self.device,
            "description": self.description,
            "hwid": self.hwid,
            "usb_id": self.usb_id,
            "serial_number": self.serial_number,
            "by_id": list(self.by_id),
        }

    def line(self) -> str:
        parts = [self.device]
        if self.description and self.description != "n/a":
            parts.append(self.description)
        if self.usb_id:
            parts.append(
                f"USB {self.usb_id}" + (f" serial {self.serial_number}" if self.serial_number else "")
            )
        parts += list(self.by_id)
        return "  ".join(parts)


@dataclass(frozen=True)
class PortListing:
    """The serial ports and the running emulators (their announced ``--json`` lines)."""

    serial: tuple[SerialPort, ...] = ()
    emulators: tuple[dict[str, Any], ...] = field(default=())

    def as_dict(self) -> dict[str, Any]:
        return {"serial": [p.as_dict() for p in self.serial], "emulators": [dict(e) for e in self.emulators]}

    def urls(self) -> list[str]:
        """What one may pass as ``--port``: each serial port (its by-id name when it has one), then each
        emulator's link."""
        urls = [p.by_id[0] if p.by_id else p.device for p in self.serial]
        for emulator in self.emulators:
            urls += emulator_urls(emulator)
        return urls


def by_id_names(folder: Path = BY_ID_DIR) -> dict[str, list[str]]:
    """Resolved device path -> its ``/dev/serial/by-id`` names."""
    names: dict[str, list[str]] = {}
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return names
    for entry in entries:
        try:
            target = os.path.realpath(entry)
        except OSError:
            continue
        names.setdefault(target, []).append(str(entry))
    return names


def serial_ports(by_id_folder: Path = BY_ID_DIR) -> list[SerialPort]:
    """This machine's serial ports (pyserial's listing), each with its by-id names."""
    stable = by_id_names(by_id_folder)
    ports = []
    for info in sorted(pyserial_ports.comports(), key=lambda i: i.device):
        ports.append(
            SerialPort(
                device=info.device,
                description=info.description or "",
                hwid=info.hwid or "",
                vid=info.vid,
                pid=info.pid,
                serial_number=info.serial_number,
                by_id=tuple(stable.get(os.path.realpath(info.device), ())),
            )
        )
    return ports


def list_ports() -> PortListing:
    """The serial ports and the emulators running now."""

    try:
        emulators = running_emulators()
    except Exception:  # an unreadable runtime folder never hides the serial ports
        emulators = []
    return PortListing(tuple(serial_ports()), tuple(emulators))


def emulator_urls(info: dict[str, Any]) -> list[str]:
    """Where an announced emulator listens: its pty's link (else the pty), then every other endpoint by
    scheme (``endpoints`` of its ``--json`` line; an older emulator's line names only ``pty`` and ``tcp``)."""
    endpoints = info.get("endpoints") or {"pty": info.get("pty"), "tcp": info.get("tcp")}
    pty = info.get("link") or endpoints.get("pty")
    return [u for u in (pty, *(url for scheme, url in endpoints.items() if scheme != "pty")) if u]


def emulator_line(info: dict[str, Any]) -> str:
    where = emulator_urls(info)
    boards = ", ".join(f"0x{b:02X}" if isinstance(b, int) else str(b) for b in info.get("boards", []))
    speed = info.get("speed")
    observe = f", observers at {info['observe']}" if info.get("observe") else ""
    return (
        f"{'  '.join(where)}  emulator pid {info.get('pid')}: boards {boards or '?'}, "
        f"{info.get('plant', '?')} plant, speed {speed}{observe}"
    )


def port_lines(listing: PortListing) -> list[str]:
    """The listing as lines for people."""
    lines = ["serial ports:"]
    lines += [f"  {p.line()}" for p in listing.serial] or ["  none found"]
    lines.append("emulators running:")
    lines += [f"  {emulator_line(e)}" for e in listing.emulators] or ["  none (start one: pneumo-emulator)"]
    return lines


def not_found_hint() -> str:
    """What a "port not found" error adds: the ports there are, or that there are none."""
    try:
        urls = list_ports().urls()
    except Exception:
        return "'pneumo-bench ports' lists the serial ports and running emulators"
    if not urls:
        return "no serial port or running emulator found (is the adapter plugged in?)"
    shown = ", ".join(urls[:HINT_PORTS_MAX]) + (", ..." if len(urls) > HINT_PORTS_MAX else "")
    return f"ports here: {shown}; 'pneumo-bench ports' says more"
