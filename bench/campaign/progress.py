"""Progress of a campaign on the terminal: experiments done and device time, as a bar or as lines."""

from __future__ import annotations

import sys
import time
from typing import TextIO

PROGRESS_BAR_WIDTH: int = 30
"""Characters of the campaign progress bar."""

PROGRESS_REFRESH_S: float = 0.2
"""Shortest wall time between two redraws of the progress line."""


class ConsoleProgress:
    """Redraws one status line on a terminal; prints one line per run otherwise (logs, CI)."""

    def __init__(self, total_runs: int, total_device_s: float, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.total_runs = total_runs
        self.total_device_s = total_device_s
        self.done_runs = 0
        self.done_device_s = 0.0
        self._run_key = ""
        self._run_device_s = 0.0
        self._run_fraction = 0.0
        self._last_draw = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._t0 = time.monotonic()

    def skipped(self, key: str, device_s: float) -> None:
        """A run that was already completed (resume)."""
        self.done_runs += 1
        self.done_device_s += device_s
        self._line(f"[{self.done_runs}/{self.total_runs}] {key}: already completed")

    def run_started(self, key: str, device_s: float) -> None:
        self._run_key = key
        self._run_device_s = device_s
        self._run_fraction = 0.0
        self._draw(force=True)

    def ticks(self, done: int, total: int) -> None:
        """Device time within the current run (plan ticks done of all)."""
        self._run_fraction = done / total if total else 1.0
        self._draw()

    def run_finished(self, key: str, status: str, samples: int, lost_samples: int, wall_s: float) -> None:
        self.done_runs += 1
        self.done_device_s += self._run_device_s
        self._run_fraction = 0.0
        self._line(
            f"[{self.done_runs}/{self.total_runs}] {key}: {status}, {samples} samples, {lost_samples} lost, "
            f"{self._run_device_s:.1f} s device in {wall_s:.1f} s"
        )

    def run_failed(self, key: str, error: str) -> None:
        """A run failed for good (every attempt)."""
        self._line(f"{key}: FAILED: {error}")

    def message(self, text: str) -> None:
        self._line(text)

    def step(self, text: str) -> None:
        """A step within the work in progress (a calibration probe): on a terminal's status line only."""
        self._run_key = text
        self._draw()

    def _line(self, text: str) -> None:
        if self._tty:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        self.stream.flush()

    def _draw(self, force: bool = False) -> None:
        if not self._tty:
            return
        now = time.monotonic()
        if not force and now - self._last_draw < PROGRESS_REFRESH_S:
            return
        self._last_draw = now
        device = self.done_device_s + self._run_fraction * self._run_device_s
        frac = device / self.total_device_s if self.total_device_s else 1.0
        filled = round(frac * PROGRESS_BAR_WIDTH)
        bar = "#" * filled + "-" * (PROGRESS_BAR_WIDTH - filled)
        self.stream.write(
            f"\r\033[K[{bar}] {self.done_runs}/{self.total_runs} runs, device {device:.0f}/"
            f"{self.total_device_s:.0f} s, wall {now - self._t0:.0f} s  {self._run_key}"
        )
        self.stream.flush()
