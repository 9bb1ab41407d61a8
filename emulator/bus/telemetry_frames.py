"""How the bridge packs its streamed boards' samples into telemetry frames, with batching in time.

Each telemetry tick gives one sample per streamed board (or none, for a board that did not answer). Without
batching (TELEMETRY_BATCH 1) the tick's samples go out at once, up to MAX_TELEMETRY_SAMPLES per frame. With
TELEMETRY_BATCH k > 1, whole ticks (every streamed board answered) are held until the frame carries
min(k, MAX_TELEMETRY_SAMPLES // boards) of them: at 1 board four ticks a frame, at 2 boards two, from 3
boards on one (a frame is already full). A tick with a board missing is never batched: the ticks held go
out, then that tick alone, so the host's rule for a sample's tick (docs/protocol.md, "Telemetry batching":
a new tick begins at a sample whose board address is not above the previous sample's) never meets a frame
it could misread. A frame waits at most k - 1 telemetry periods; the bridge also sends what it holds when
the stream is reconfigured and, in lockstep, after the last granted tick, so a host never waits for samples
of ticks that have run.

The C bridge (``firmware/app/pn_bridge.c``, ``gather_telemetry``) packs the same frames.
"""

from __future__ import annotations

from collections.abc import Sequence

from protocol.constants import MAX_TELEMETRY_SAMPLES

Payload = tuple[int, bytes]
"""A telemetry frame to send: the tick of its first sample, its samples' bytes."""


class TelemetryPacker:
    """The ticks held for the next telemetry frame (see the module doc)."""

    def __init__(self) -> None:
        self.batch = 1
        """TELEMETRY_BATCH: most ticks one frame may carry."""
        self._first_tick = 0
        self._held = b""
        self._ticks = 0

    @property
    def holding(self) -> bool:
        """Ticks are held for the next frame."""
        return self._ticks > 0

    def add_tick(self, tick: int, samples: Sequence[bytes | None]) -> list[Payload]:
        """One telemetry tick's samples, one per streamed board in stream order (None: no answer); the
        frames now due."""
        per_frame = min(self.batch, MAX_TELEMETRY_SAMPLES // len(samples)) if samples else 1
        if per_frame > 1 and None not in samples:
            if not self._ticks:
                self._first_tick = tick
            self._held += b"".join(samples)  # type: ignore[arg-type]  # no None: checked above
            self._ticks += 1
            return self.flush() if self._ticks >= per_frame else []
        frames = self.flush()
        for start in range(0, len(samples), MAX_TELEMETRY_SAMPLES):
            chunk = samples[start : start + MAX_TELEMETRY_SAMPLES]
            frames.append((tick, b"".join(s for s in chunk if s is not None)))
        return frames

    def flush(self) -> list[Payload]:
        """The frame of the ticks held, if any."""
        if not self._ticks:
            return []
        frame = (self._first_tick, self._held)
        self._held, self._ticks = b"", 0
        return [frame]
