"""How the boards of an emulated bus are numbered: their I2C addresses and their plants' noise seeds."""

from __future__ import annotations

from protocol.constants import DEFAULT_ACTUATOR_ADDRESS

MAX_BOARD_COUNT: int = 16
"""Most actuator boards the emulated bridge's I2C bus holds."""

PLANT_SEED_STRIDE: int = 1 << 8
"""build_bridge seeds board i's plant with seed * PLANT_SEED_STRIDE + i: distinct per board (up to 256)."""


def default_addresses(n_boards: int) -> tuple[int, ...]:
    """Consecutive addresses from DEFAULT_ACTUATOR_ADDRESS (0x10, 0x11, ...)."""
    return tuple(range(DEFAULT_ACTUATOR_ADDRESS, DEFAULT_ACTUATOR_ADDRESS + n_boards))


def plant_seed(seed: int | None, index: int) -> int | None:
    """The sensor-noise seed of the index-th board's plant: distinct per board, fixed by ``seed``."""
    return None if seed is None else seed * PLANT_SEED_STRIDE + index
