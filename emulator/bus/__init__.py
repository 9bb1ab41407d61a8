"""The bridge board and its I2C bus of actuator boards, plus the simulation-only fixture device (sans-I/O)."""

from __future__ import annotations

from emulator.bus.bridge import Bridge
from emulator.bus.fixture import FixtureDevice
from emulator.bus.i2cbus import BoardSlot, I2CBus

__all__ = ["BoardSlot", "Bridge", "FixtureDevice", "I2CBus"]
