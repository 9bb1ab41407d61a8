"""``pneumo-emulator --nv-store FILE``: the boards' non-volatile memories kept in a file, not in the process.

Without the flag each emulator process holds its boards' stores in memory, initialised from the
commissioned values of their plants (:mod:`emulator.commissioning`), so that runs and seeded sweeps never
leak settings into each other. With it, FILE holds each board's memory as the hex of the image bytes
(``protocol/nvstore.py``; the same bytes in both firmwares):

    {"format": "pneumo-hil nv store", "boards": {"0x10": "504e..."}}

A board that FILE does not name starts commissioned, as without the flag; every SAVE or ERASE of any
board rewrites FILE (a new file renamed over the old one, so a reader never sees half of it). A FILE that
is not such a document is refused at start with the reason (exit 2), and is left as it is.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Final

from emulator.firmware.store import NvMemory
from protocol.nvstore import NV_IMAGE_SIZE

FORMAT: Final = "pneumo-hil nv store"
MAX_FILE_BYTES: Final = 1 << 20
"""A store file is a few kB; a larger file is not one (and is not read whole)."""


class NvFileError(ValueError):
    """FILE is not a store file (the message says why)."""


class NvStoreFile:
    """The memories of the boards at ``path`` (read once at start); :meth:`memory` gives each board its
    memory, which writes the file back on every change."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._images: dict[int, bytes] = _read(path) if path.exists() else {}

    def memory(self, address: int, commissioned: bytes) -> NvMemory:
        """The memory of board ``address``: its image from the file, else ``commissioned``."""
        image = self._images.get(address, commissioned)
        self._images[address] = image

        def written(data: bytes) -> None:
            self._images[address] = data
            self._write()

        return NvMemory(image, written)

    def _write(self) -> None:
        body = {"format": FORMAT, "boards": {f"0x{a:02X}": d.hex() for a, d in sorted(self._images.items())}}
        directory = self.path.parent if str(self.path.parent) else Path(".")
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=directory)
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            json.dump(body, out, indent=1)
            out.write("\n")
        os.replace(tmp, self.path)


def _read(path: Path) -> dict[int, bytes]:
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise NvFileError(f"{path}: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise NvFileError(f"{path}: larger than {MAX_FILE_BYTES} bytes, not a store file")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise NvFileError(f"{path}: not a JSON store file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("boards"), dict):
        raise NvFileError(f'{path}: not a store file (expected {{"format": "{FORMAT}", "boards": {{...}}}})')
    images: dict[int, bytes] = {}
    for key, value in doc["boards"].items():
        try:
            address = int(key, 0)
            image = bytes.fromhex(value)
        except (TypeError, ValueError):
            raise NvFileError(f"{path}: boards.{key}: not a board address and the hex of its image") from None
        if len(image) != NV_IMAGE_SIZE:
            raise NvFileError(f"{path}: boards.{key}: {len(image)} bytes, an image has {NV_IMAGE_SIZE}")
        images[address] = image
    return images
