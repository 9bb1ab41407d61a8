"""When each tick ran, in wall time: a side channel for measuring latency from the device tick (benchmarks).

Off by default; ``pneumo-emulator --tick-stamps FILE`` turns it on. Right before a tick runs (after the
links' input was read, as the bridge takes that tick's telemetry samples), the emulator appends one record
to FILE: the tick's index - the ``tick`` its telemetry frames carry - as a little-endian u32, and the host's
wall clock (``time.time()``, Unix seconds) as a little-endian f64. Nothing of it travels on the wire: a
benchmark joins a sample's arrival anywhere (the dashboard page's draw) with its tick's stamp by tick.
In lockstep a tick can be stamped more than once (the clock looks for credit before each tick): the last
stamp of a tick is when it ran.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import BinaryIO, Final

RECORD: Final = struct.Struct("<Id")
"""One stamp: the tick (u32) and the wall time it ran at (f64 Unix seconds)."""
FLUSH_EVERY: Final = 100
"""Stamps buffered before a write (once a second in real time)."""


class TickStamps:
    """Appends stamps to a file (module doc)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: BinaryIO = path.open("wb")
        self._pending: list[bytes] = []

    def note(self, tick: int) -> None:
        self._pending.append(RECORD.pack(tick & 0xFFFF_FFFF, time.time()))
        if len(self._pending) >= FLUSH_EVERY:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            self._file.write(b"".join(self._pending))
            self._file.flush()
            self._pending.clear()

    def close(self) -> None:
        self.flush()
        self._file.close()


def read_tick_stamps(path: Path) -> dict[int, float]:
    """Tick -> the wall time it ran at (the last stamp of each tick)."""
    data = path.read_bytes()
    usable = len(data) - len(data) % RECORD.size
    return {tick: at for tick, at in RECORD.iter_unpack(data[:usable])}
