"""Print docs/plant.md's parameter table from the code: every parameter of the default physical plant, its
value, its physical range and source (emulator/plant/ranges.py for what a fit may move; the fixed ones'
sources below). ``--check docs/plant.md`` exits 1 when the file's table differs from the code's.

Usage: ``python3 scripts/plant_table.py [--check docs/plant.md | --write docs/plant.md]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from emulator import plant_param_defaults, plant_param_ranges, valve_layouts

BEGIN = "<!-- plant table: python3 scripts/plant_table.py -->"
END = "<!-- end of plant table -->"

FIXED: dict[str, tuple[str, str]] = {
    "cylinder.bore_mm": ("-", "ISO 6432 mini cylinder; paper: up to 120 N, (Ps - Pa) A1"),
    "cylinder.rod_mm": ("-", "ISO 6432: a 6 mm rod on a 16 mm bore"),
    "cylinder.stroke_mm": ("-", "paper, section 2: 200 mm stroke"),
    "air.atmosphere_pa": ("-", "standard atmosphere"),
    "air.temperature_k": ("-", "ISO 8778 reference (20 C)"),
    "valves.layout": (" / ".join(valve_layouts()), "what the valves do at rest (docs/plant.md, Valves)"),
    "valves.mode": ("switched / averaged", "numerics: the exact lift, or its mean over the sample"),
    "valves.laminar_ratio": ("-", "numerics: ISO 6358's flow made linear near zero pressure difference"),
    "friction.model": ("stribeck", "emulator/plant/friction.py"),
    "mechanics.payload_kg": ("-", "set by the fixture (Table 3: 3 kg)"),
    "mechanics.mounting": (
        "horizontal / vertical / vertical_rod_up",
        "set per experiment (Table 3: vertical)",
    ),
    "mechanics.gravity_m_s2": ("-", "docs/paper.md, Compliance: 9.81"),
    "sensors.position_noise_counts": ("-", "off by default"),
    "sensors.force_noise_n": ("-", "off by default"),
    "integrator.sample_time_s": ("-", "paper: Ts = 0.01 s"),
    "integrator.max_step_s": ("-", "numerics (docs/plant.md, Numerics)"),
    "initial.position_mm": ("-", "at rest mid-stroke"),
    "initial.pressure_1_pa": ("-", "at rest, vented"),
    "initial.pressure_2_pa": ("-", "at rest, vented"),
    "initial.clamped": ("-", "rod free"),
}


def _value(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return f"`{value}`" if isinstance(value, str) else str(value)


def table() -> str:
    """The markdown table (between the BEGIN and END markers)."""
    defaults = plant_param_defaults("nonlinear")
    ranges = {r.name: r for r in plant_param_ranges()}
    lines = [BEGIN, "", "| parameter | default | physical range | source |", "|---|---|---|---|"]
    for section, fields in defaults.items():
        for key, value in fields.items():
            name = f"{section}.{key}"
            if name in ranges:
                r = ranges[name]
                span = f"{r.low:g} - {r.high:g}" + (" (log)" if r.scale == "log" else "")
                lines.append(f"| {name} | {_value(value)} | {span} | {r.source} |")
            else:
                span, source = FIXED.get(name, ("-", ""))
                lines.append(f"| {name} | {_value(value)} | {span} | {source} |")
    lines += ["", END]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--check", type=Path, metavar="FILE", help="compare with the table in FILE")
    group.add_argument("--write", type=Path, metavar="FILE", help="replace the table in FILE")
    args = parser.parse_args(argv)
    text = table()
    if args.check is None and args.write is None:
        print(text)
        return 0
    path = args.check or args.write
    doc = path.read_text(encoding="utf-8")
    if BEGIN not in doc or END not in doc:
        print(f"{path} has no plant table (markers {BEGIN!r} ... {END!r})", file=sys.stderr)
        return 1
    current = doc[doc.index(BEGIN) : doc.index(END) + len(END)]
    if args.write is not None:
        path.write_text(doc.replace(current, text), encoding="utf-8")
        return 0
    if current != text:
        print(f"{args.check}'s plant table differs from the code's; regenerate it", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
