"""The emulated PSoC board: firmware loop, I2C bus, pneumatic plant, pty and TCP endpoints.

The public surface a host program may rely on (the bench's launcher starts ``python -m emulator``): the
command line, and the plant kinds it accepts.
"""

from emulator.plant.factory import KINDS as PLANT_KINDS

__all__ = ["PLANT_KINDS"]
