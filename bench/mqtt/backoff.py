"""Reconnect delays: capped exponential backoff with partial jitter (pure, seedable)."""

from __future__ import annotations

import random

BACKOFF_INITIAL_S: float = 0.1
BACKOFF_MAX_S: float = 5.0
BACKOFF_FACTOR: float = 2.0
"""Reconnect delays: initial * factor**attempt, capped at max (full jitter below it)."""

BACKOFF_JITTER: float = 0.5
"""Fraction of each delay that is randomised (0 = none, 1 = full jitter): benches restarted together by a
broker restart do not reconnect in lock step."""


class Backoff:
    """Delay before reconnect attempt k (k = 0, 1, ... since the last success):

        d_k = min(max_s, initial_s * factor**k),  delay_k = d_k * (1 - jitter * U),  U ~ uniform[0, 1)

    so every delay lies in [(1 - jitter) d_k, d_k]. :meth:`reset` after a successful connection.
    """

    def __init__(
        self,
        initial_s: float = BACKOFF_INITIAL_S,
        max_s: float = BACKOFF_MAX_S,
        factor: float = BACKOFF_FACTOR,
        jitter: float = BACKOFF_JITTER,
        rng: random.Random | None = None,
    ) -> None:
        if not initial_s > 0:
            raise ValueError(f"backoff initial delay must be > 0 s, got {initial_s}")
        if not max_s >= initial_s:
            raise ValueError(f"backoff max delay {max_s} s must be >= the initial delay {initial_s} s")
        if not factor >= 1:
            raise ValueError(f"backoff factor must be >= 1, got {factor}")
        if not 0 <= jitter <= 1:
            raise ValueError(f"backoff jitter must be in [0, 1], got {jitter}")
        self._initial_s = initial_s
        self._max_s = max_s
        self._factor = factor
        self._jitter = jitter
        self._rng = rng if rng is not None else random.Random()
        self._attempt = 0

    @property
    def attempt(self) -> int:
        """Failed attempts since the last :meth:`reset`."""
        return self._attempt

    def ceiling_s(self, attempt: int) -> float:
        """d_k, the delay before jitter, for attempt ``attempt``."""
        if attempt <= 0:
            return self._initial_s
        # Stop multiplying once capped (no float overflow however long the broker stays away).
        delay = self._initial_s
        for _ in range(attempt):
            delay *= self._factor
            if delay >= self._max_s:
                return self._max_s
        return delay

    def next_delay(self) -> float:
        """The delay before the next attempt; counts the attempt."""
        ceiling = self.ceiling_s(self._attempt)
        self._attempt += 1
        return ceiling * (1.0 - self._jitter * self._rng.random())

    def reset(self) -> None:
        self._attempt = 0
