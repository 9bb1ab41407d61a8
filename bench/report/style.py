"""How the report's figures draw what they draw, stated once for the figures and for the captions that
explain them (no matplotlib here: the text side imports this without loading a plotting library)."""

from __future__ import annotations

COLORS: dict[str, str] = {"simulation": "tab:blue", "experiment": "tab:red", "paper_law": "tab:gray"}
STYLES: dict[str, str] = {"simulation": "--", "experiment": "-", "paper_law": ":"}
"""Each column's colour and line style: the same on every figure."""

DITHER_WINDOW_S: float = 0.1
"""A dithering signal is drawn as its mean over this window (centred) inside its min-max over the same."""

DITHER_EXTREMA_FRACTION: float = 0.1
"""A signal dithers when more than this fraction of its samples are local extrema (the first difference
changes sign): a response is smooth, a PWM toggling between two levels is not."""

FIGURE_NOTE: str = (
    "simulation dashed, experiment solid, paper law dotted; a signal that dithers (PWM, force between two "
    f"ADC counts) is drawn as its mean over {DITHER_WINDOW_S:g} s inside its min-max band over the same"
)
"""What every figure's caption adds."""
