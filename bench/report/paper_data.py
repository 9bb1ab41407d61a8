"""The paper's published figures (Tables 1, 2 and 3), as data, with where each comes from.

Source: "System Identification and Embedded Controller Design for Pneumatic Actuator with Stiffness
Characteristic", section 7 (``/work/shared/paper/pfc-o-pneumatic-actuator.txt``). The tables do not state
the step amplitudes (docs/paper.md); ours are in the campaign file. Table 3's theory column is eq (27),
delta = m g / ks with m = 3 kg and g = 9.81 m/s^2 (docs/paper.md: Table 3 uses 9.81).
"""

from __future__ import annotations

from typing import Any

TABLE3_GRAVITY_M_S2: float = 9.81
"""g of eq (27), delta = m g / ks; docs/paper.md: Table 3 uses 9.81 (the text's 9.8 is not used)."""

TABLE1_POSITION: dict[str, dict[str, float]] = {
    "simulation": {"settling_s": 0.79, "rise_s": 0.57, "ess_pct": 0.01},
    "experiment": {"settling_s": 1.12, "rise_s": 0.80, "ess_pct": 0.03},
}
"""Table 1: simulated (MATLAB Simulink on eq 6) and experimental (NI devices) position step performance."""

TABLE2_FORCE: dict[str, dict[str, float]] = {
    "simulation": {"settling_s": 0.2788, "rise_s": 0.1601, "ess_pct": 0.01},
    "experiment": {"settling_s": 0.935, "rise_s": 0.3616, "ess_pct": 0.08},
}
"""Table 2: simulated (eq 7) and experimental force step performance, rod clamped."""

TABLE3_MASS_KG: float = 3.0
"""Section 7.2.2: the 3 kg mass attached in the vertical direction."""

TABLE3_DEFLECTION: tuple[dict[str, float], ...] = (
    {"ks_n_per_mm": 0.5, "theory_mm": 58.86, "ni_mm": 58.23, "embedded_mm": 57.50},
    {"ks_n_per_mm": 1.0, "theory_mm": 29.43, "ni_mm": 29.01, "embedded_mm": 28.17},
    {"ks_n_per_mm": 2.0, "theory_mm": 14.72, "ni_mm": 16.80, "embedded_mm": 15.94},
)
"""Table 3: deflection under the 3 kg mass: theory (eq 27), real time on NI devices, on the embedded PSoC."""


def paper_summary() -> dict[str, Any]:
    """The paper's figures in ``summary.json``'s ``"paper"`` layout (a fresh copy each call)."""
    return {
        "table1": {col: dict(vals) for col, vals in TABLE1_POSITION.items()},
        "table2": {col: dict(vals) for col, vals in TABLE2_FORCE.items()},
        "table3": [dict(row) for row in TABLE3_DEFLECTION],
        "table3_mass_kg": TABLE3_MASS_KG,
    }
