"""The firmwares the emulator runs on the bridge and every board (``--firmware``): its public list."""

from __future__ import annotations

from typing import Final

FIRMWARES: Final = ("python", "c")
"""The Python one (emulator/firmware, emulator/bus) or the C99 one (firmware/, compiled for the host on first
use)."""
