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


SIMULATION_REASONS: dict[tuple[str, str], str] = {
    ("table1", "rise_s"): (
        "the paper's stated parameters (psi 0.95, n 2, observer poles 0.05/0.04/0.001 on eq 6) rise in "
        "0.43 s for a step small enough not to saturate the PWM and reach Table 1's 0.57 s only near a "
        "90 mm step, where they settle in 0.98 s: no amplitude gives Table 1's rise and settling together "
        "(docs/paper.md, Tables and step amplitudes)"
    ),
    ("table1", "settling_s"): (
        "the paper's stated parameters settle in 0.78 s only for a step small enough not to saturate the "
        "PWM, where they rise in 0.43 s instead of 0.57 s; larger steps saturate at +-255 and settle later "
        "(80 mm: 0.93 s): no amplitude gives Table 1's rise and settling together (docs/paper.md, Tables and "
        "step amplitudes)"
    ),
    ("table2", "rise_s"): (
        "the paper's stated parameters (psi 0.92, n 2, observer poles 0.05/0.23/0.01 on eq 7) rise in "
        "0.26-0.27 s at every amplitude from 30 to 120 N (the force loop does not saturate); no reading of "
        "them reproduces Table 2's 0.16 s (psi = 0.92^2 gives 0.14 s, the nearest; docs/paper.md, PFC law)"
    ),
    ("table2", "settling_s"): (
        "the paper's stated parameters settle in 0.48-0.50 s at every amplitude from 30 to 120 N; no reading "
        "of them reproduces Table 2's 0.279 s (psi = 0.92^2 gives 0.25 s, the nearest; docs/paper.md, PFC "
        "law)"
    ),
    ("table2", "ess_pct"): (
        "the simulation column reads the force through eq (40)'s ADC as the board does: one count "
        "(0.8437 N) is 0.94 % of a 90 N step, so where the loop rests between two counts the error is "
        "bounded by the count, not by the law; the paper's Simulink model had no ADC (docs/paper.md, Force "
        "sensor)"
    ),
}
"""Why the simulation column cannot give the paper's simulated figure, where docs/paper.md shows that the
stated parameters (eq 6/7, psi, n, the observer poles) cannot: shown beside a simulation figure that misses.
The linear loop's figures quoted are the python-control reference's (bench/report/reference.py) on eq 6/7,
which no plant change moves."""
