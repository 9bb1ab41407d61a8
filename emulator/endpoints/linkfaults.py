"""Seeded, deterministic link-fault injection: dropped bytes and flipped bits on one link direction.

The fixture device's LINK_DROP_PPM and LINK_BER_PPM registers set the rates; the endpoint applies them
here to every byte it passes. Each byte is lost independently with probability p_drop = drop_ppm / 1e6
and each bit is inverted independently with probability p_bit = ber_ppm / 1e6 (a binary symmetric
channel). Drawing one random number per byte would cost more than the frame codec, so the injector draws
the *gap* to the next event instead: for independent events of probability p the number of non-events
before the next one is geometric, P(gap = k) = (1 - p)^k p, sampled by inversion as
k = floor(ln(1 - U) / ln(1 - p)) with U uniform in [0, 1). The result does not depend on how the stream
is chunked into calls, only on the seed and the byte stream: the same seed gives the same faults.
"""

from __future__ import annotations

import math
import random

PPM_PER_UNIT: float = 1e6
"""Parts per million in one (fault rates are given in ppm)."""

BITS_PER_BYTE = 8
NEVER = math.inf


class LinkFaultInjector:
    """Drops bytes and flips bits of a byte stream at configurable rates, reproducibly from a seed.

    Bit errors are applied first (noise on the wire), then byte drops (a lost or overrun byte); a byte
    that is both flipped and dropped is simply gone. Counters: ``bytes_dropped``, ``bits_flipped``.
    """

    __slots__ = (
        "_ber_ppm",
        "_drop_ppm",
        "_drop_rng",
        "_flip_rng",
        "_log_keep_bit",
        "_log_keep_byte",
        "_to_next_drop",
        "_to_next_flip",
        "bits_flipped",
        "bytes_dropped",
    )

    def __init__(self, seed: int | str) -> None:
        # one generator per fault kind, so the draws of one never shift the other's with the chunking
        self._drop_rng = random.Random(f"{seed}/drop")
        self._flip_rng = random.Random(f"{seed}/flip")
        self._drop_ppm = 0
        self._ber_ppm = 0
        self._log_keep_byte = 0.0
        self._log_keep_bit = 0.0
        self._to_next_drop: float = NEVER  # bytes to pass before the next dropped byte
        self._to_next_flip: float = NEVER  # bits to pass before the next flipped bit
        self.bytes_dropped = 0
        self.bits_flipped = 0

    @property
    def active(self) -> bool:
        """True when any fault rate is nonzero."""
        return self._drop_ppm > 0 or self._ber_ppm > 0

    @property
    def rates_ppm(self) -> tuple[int, int]:
        """(byte drop rate, bit error rate), both in parts per million."""
        return self._drop_ppm, self._ber_ppm

    def configure(self, drop_ppm: int, ber_ppm: int) -> None:
        """Set the byte drop rate and the bit error rate (ppm, 0..1e6); no-op when unchanged."""
        for name, value in (("drop_ppm", drop_ppm), ("ber_ppm", ber_ppm)):
            if not 0 <= value <= PPM_PER_UNIT:
                raise ValueError(f"{name} must be within 0..{int(PPM_PER_UNIT)} ppm, got {value}")
        if drop_ppm != self._drop_ppm:
            self._drop_ppm = drop_ppm
            self._log_keep_byte = _log_keep(drop_ppm)
            self._to_next_drop = self._gap(self._drop_rng, self._log_keep_byte)
        if ber_ppm != self._ber_ppm:
            self._ber_ppm = ber_ppm
            self._log_keep_bit = _log_keep(ber_ppm)
            self._to_next_flip = self._gap(self._flip_rng, self._log_keep_bit)

    def apply(self, data: bytes) -> bytes:
        """The bytes that come out of the faulty link when ``data`` goes in."""
        n_bytes = len(data)
        n_bits = n_bytes * BITS_PER_BYTE
        if self._to_next_flip >= n_bits and self._to_next_drop >= n_bytes:
            self._to_next_flip -= n_bits
            self._to_next_drop -= n_bytes
            return data
        buf = bytearray(data)
        position = self._to_next_flip
        while position < n_bits:
            bit = int(position)
            buf[bit // BITS_PER_BYTE] ^= 1 << (bit % BITS_PER_BYTE)
            self.bits_flipped += 1
            position += 1 + self._gap(self._flip_rng, self._log_keep_bit)
        self._to_next_flip = position - n_bits
        position = self._to_next_drop
        if position < n_bytes:
            kept = bytearray()
            start = 0
            while position < n_bytes:
                index = int(position)
                kept += buf[start:index]
                start = index + 1
                self.bytes_dropped += 1
                position += 1 + self._gap(self._drop_rng, self._log_keep_byte)
            kept += buf[start:]
            buf = kept
        self._to_next_drop = position - n_bytes
        return bytes(buf)

    @staticmethod
    def _gap(rng: random.Random, log_keep: float) -> float:
        """Events skipped before the next one: geometric with log(1 - p) = log_keep (inf when p = 0)."""
        if log_keep == 0.0:
            return NEVER
        if log_keep == -math.inf:
            return 0.0
        return float(math.floor(math.log1p(-rng.random()) / log_keep))


def _log_keep(rate_ppm: int) -> float:
    """ln(1 - p) for p = rate_ppm / 1e6 (0 for p = 0, -inf for p = 1)."""
    p = rate_ppm / PPM_PER_UNIT
    return -math.inf if p >= 1.0 else math.log1p(-p)
