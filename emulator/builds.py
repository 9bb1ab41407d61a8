"""Which build of the Python firmware runs: FIRMWARE_BUILD, the hash of its sources.

The Python firmware's behaviour is the code of ``protocol/`` (the tables and formats), ``emulator/firmware/``
(the board) and ``emulator/bus/`` (the bridge and the fixture): the first 32 bits of the SHA-256 over those
files (path and content, in path order) name the build, as the C build's hash names its sources, compiler
and flags (``emulator.cfirmware.build.build_id``). Computed once per process.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path
from typing import Final

ROOT: Final = Path(__file__).resolve().parent.parent
SOURCE_FOLDERS: Final = ("protocol", "emulator/firmware", "emulator/bus")


@lru_cache(maxsize=1)
def python_build_id() -> int:
    """FIRMWARE_BUILD of the Python firmware."""
    h = hashlib.sha256()
    for folder in SOURCE_FOLDERS:
        for path in sorted((ROOT / folder).glob("*.py")):
            h.update(path.relative_to(ROOT).as_posix().encode() + b"\0")
            h.update(path.read_bytes())
    return int.from_bytes(h.digest()[:4], "big")
