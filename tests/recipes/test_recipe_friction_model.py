"""docs/architecture.md, "Add a friction model": one class appended to emulator/plant/friction.py of a copy
of the package, selected by ``friction.model`` in a plant parameter file, runs in the plant with no other
edit."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TOY_MODEL = '''

@register
class ToyDryFriction(FrictionModel):
    """A toy: dry friction of ten times the Coulomb force whatever the speed (no Stribeck drop)."""

    name = "toy_dry"

    def __init__(self, params: FrictionParams) -> None:
        super().__init__(params)
        self.drag_n = 10.0 * params.coulomb_n

    def sliding_n(self, speed_m_s: float) -> float:
        return self.drag_n
'''

PLANT_FILE = """kind = "nonlinear"
[friction]
model = "{model}"
"""

RUN = """
import json, sys
from emulator.plant.factory import make_plant
from emulator.plant.params import load_params

params = load_params(sys.argv[1])
plant = make_plant("nonlinear", params, seed=0)
for _ in range(30):  # 0.3 s at PWM 160 from mid-stroke
    plant.step(160)
print(json.dumps({"model": params.friction.model, "position_mm": plant.position_mm}))
"""


def test_a_friction_model_added_to_friction_py_alone_runs_in_the_plant(tmp_path: Path) -> None:
    copy = tmp_path / "pkg"
    for package in ("protocol", "emulator"):
        shutil.copytree(ROOT / package, copy / package, ignore=shutil.ignore_patterns("__pycache__"))
    friction = copy / "emulator" / "plant" / "friction.py"
    friction.write_text(friction.read_text() + TOY_MODEL)  # the one edit
    env = {**os.environ, "PYTHONPATH": str(copy)}
    moved = {}
    for model in ("stribeck", "toy_dry"):
        plant_file = tmp_path / f"{model}.toml"
        plant_file.write_text(PLANT_FILE.format(model=model))
        result = subprocess.run(
            [sys.executable, "-c", RUN, str(plant_file)],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
            timeout=120,
            check=False,
        )
        assert result.returncode == 0, result.stderr
        out = json.loads(result.stdout.strip().splitlines()[-1])
        assert out["model"] == model
        moved[model] = out["position_mm"] - 100.0
    assert moved["stribeck"] > 5.0  # the rod extends
    assert 0.0 < moved["toy_dry"] < moved["stribeck"]  # the toy's drag slows it: the toy model ran
