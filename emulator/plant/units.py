"""Unit conversions between the plant's parameter units (mm, cm^3) and the SI units it integrates in."""

from __future__ import annotations

MM_PER_M: float = 1000.0
"""Millimetres per metre."""

M3_PER_CM3: float = 1e-6
"""Cubic metres per cubic centimetre."""
