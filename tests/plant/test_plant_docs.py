"""The default plant is one preset file's (the paper fit's output once it has run: emulator.plant.presets.
DEFAULT), and docs/plant.md's parameter table is the code's."""

from __future__ import annotations

import subprocess
import sys

from emulator.plant.params import params_to_mapping
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.presets import DEFAULT, load_preset
from tests.helpers.processes import ENV, ROOT


def test_the_default_plant_is_its_preset_file() -> None:
    assert params_to_mapping(PhysicalParams()) == params_to_mapping(load_preset(DEFAULT))
    # the script that makes a fit's plant file the default finds nothing to change in the code
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "plant_defaults.py"), "--check"],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr


def test_the_defaults_script_names_what_differs_from_a_plant_file(tmp_path) -> None:
    text = (ROOT / "emulator" / "plant" / "presets" / "viscous_main_62b62a1.toml").read_text()
    other = tmp_path / "other.toml"
    other.write_text(text)
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "plant_defaults.py"), "--check", str(other)],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1
    assert "viscous_n_s_m" in done.stderr


def test_the_parameter_table_of_docs_plant_md_is_the_codes() -> None:
    done = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "plant_table.py"),
            "--check",
            str(ROOT / "docs" / "plant.md"),
        ],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
