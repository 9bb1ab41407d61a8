"""Make a fitted plant file the emulator's default plant: copy it to the ``paper_fit`` preset, name that
preset the default (``emulator.plant.presets.DEFAULT``) and write its values into the parameter
dataclasses' defaults (emulator/plant/physical_params.py, friction.py), so that ``PhysicalParams()`` is that
plant. ``--check`` only compares and exits 1 on a difference (tests/plant/test_plant_docs.py runs it).

Usage: ``python3 scripts/plant_defaults.py FIT/plant.toml`` (after ``pneumo-bench fit-plant paper --out
FIT``), then ``python3 scripts/plant_table.py --write docs/plant.md`` for docs/plant.md's table;
``python3 scripts/plant_defaults.py --check [FILE]`` (default: the default preset's file).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import re
import shutil
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from emulator.plant.params import load_params, params_to_mapping

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "emulator" / "plant" / "presets"
FITTED = "paper_fit"
"""The preset a fit's plant file becomes."""
CLASSES = {
    "cylinder": ("emulator/plant/physical_params.py", "CylinderParams"),
    "air": ("emulator/plant/physical_params.py", "AirParams"),
    "valves": ("emulator/plant/physical_params.py", "ValveParams"),
    "supply": ("emulator/plant/physical_params.py", "SupplyParams"),
    "leakage": ("emulator/plant/physical_params.py", "LeakageParams"),
    "mechanics": ("emulator/plant/physical_params.py", "MechanicsParams"),
    "friction": ("emulator/plant/friction.py", "FrictionParams"),
}
"""Where each section's defaults are written: a dataclass whose fields carry the defaults."""
CLASSES_MODULES = {cls: path.removesuffix(".py").replace("/", ".") for path, cls in CLASSES.values()}
LAG = ("emulator/plant/physical_params.py", "FORCE_SENSOR_LAG_S")
"""The default plant's force-sensor lag (SensorParams' own default is 0, the lag-free sensor)."""


def _literal(value: object) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "True" if value else "False"
    return repr(float(value))


def _rewrite(text: str, cls: str, values: dict[str, object], changes: list[str]) -> str:
    """``text`` with the defaults of dataclass ``cls``'s fields set to ``values``."""
    module = importlib.import_module(CLASSES_MODULES[cls])
    defaults = {f.name: f.default for f in dataclasses.fields(getattr(module, cls))}
    start = text.index(f"class {cls}")
    following = text.find("\n@dataclass", start + 1)
    end = following if following > 0 else len(text)
    block = text[start:end]
    for key, value in values.items():
        pattern = re.compile(rf"^(    {key}: (?:float|str|bool) = )([^\n]+)$", re.M)
        match = pattern.search(block)
        if match is None:
            raise SystemExit(f"{cls} has no field {key!r}")
        new = _literal(value)
        if defaults[key] != value:  # the code's default as it runs (a named constant read as its value)
            changes.append(f"{cls}.{key}: {match.group(2)} -> {new}")
            block = block[: match.start(2)] + new + block[match.end(2) :]
    return text[:start] + block + text[end:]


def apply(plant: dict[str, object], *, write: bool) -> list[str]:
    """The defaults that differ from ``plant``'s values (written when ``write``)."""
    changes: list[str] = []
    texts: dict[str, str] = {}
    for section, (path, cls) in CLASSES.items():
        text = texts.get(path) or (ROOT / path).read_text(encoding="utf-8")
        texts[path] = _rewrite(text, cls, dict(plant[section]), changes)  # type: ignore[arg-type]
    lag = float(plant["sensors"]["force_lag_s"])  # type: ignore[index]
    path, name = LAG
    text = texts[path]
    match = re.search(rf"^{name} = ([^\n]+)$", text, flags=re.M)
    if match is None:
        raise SystemExit(f"{path} has no {name}")
    from emulator.plant.physical_params import FORCE_SENSOR_LAG_S

    if lag != FORCE_SENSOR_LAG_S:
        changes.append(f"{name}: {match.group(1)} -> {lag!r}")
        texts[path] = text[: match.start(1)] + repr(lag) + text[match.end(1) :]
    if write:
        for rel, text in texts.items():
            (ROOT / rel).write_text(text, encoding="utf-8")
    return changes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plant", type=Path, nargs="?", help="a complete plant file (fit-plant's plant.toml)")
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 on a difference")
    args = parser.parse_args(argv)
    from emulator.plant.presets import DEFAULT, preset_path

    source = args.plant or preset_path(DEFAULT)
    # read as the emulator reads it (validated; what the file leaves out at the code's defaults)
    plant = params_to_mapping(load_params(source))
    changes = apply(plant, write=not args.check)
    if args.check:
        for line in changes:
            print(line, file=sys.stderr)
        return 1 if changes else 0
    target = PRESETS / f"{FITTED}.toml"
    if source.resolve() != target.resolve():
        shutil.copyfile(source, target)
    init = PRESETS / "__init__.py"
    text = init.read_text(encoding="utf-8")
    text = re.sub(r'^DEFAULT = "[^"]*"$', f'DEFAULT = "{FITTED}"', text, flags=re.M)
    init.write_text(text, encoding="utf-8")
    print("\n".join(changes) or "the defaults were already this plant's")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
