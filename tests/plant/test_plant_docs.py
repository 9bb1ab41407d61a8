"""The default plant is the paper fit's output, and docs/plant.md's parameter table is the code's."""

from __future__ import annotations

import subprocess
import sys

from emulator.plant.params import params_to_mapping
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.presets import load_preset
from tests.helpers.processes import ENV, ROOT


def test_the_default_plant_is_the_paper_fits_output_file() -> None:
    assert params_to_mapping(PhysicalParams()) == params_to_mapping(load_preset("paper_fit"))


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
