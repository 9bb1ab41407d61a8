"""The plant interface both plants share: reset, mounting, the sensor path, one friction model, no cycles."""

from __future__ import annotations

import ast
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from emulator.plant import InvalidParameterError, LinearParams, Mounting, Plant, SensorParams, make_plant
from emulator.plant.base import PlantBase, gravity_direction
from emulator.plant.friction import FRICTION_MODELS, FrictionParams, make_friction
from emulator.plant.ode import PlantOde
from emulator.plant.physical_params import MechanicsParams, PhysicalParams

ROOT = Path(__file__).resolve().parents[2]
PLANT_DIR = ROOT / "emulator" / "plant"
NOISY = SensorParams(position_noise_counts=2.0, force_noise_n=1.0)


def _noisy_physical() -> PhysicalParams:
    return dataclasses.replace(PhysicalParams(), sensors=NOISY)


def _record(plant: Plant, duties: list[int]) -> list[tuple[int, int, float, float]]:
    out = []
    for duty in duties:
        plant.step(duty)
        out.append((plant.position_counts, plant.force_count, plant.position_mm, plant.force_n))
    return out


DUTIES = [200] * 20 + [-150] * 25 + [60] * 15


@pytest.mark.parametrize("kind", ["nonlinear", "linear"])
@pytest.mark.parametrize("seed", [7, None])
def test_a_reset_plant_replays_bit_for_bit(kind: str, seed: int | None) -> None:
    params = _noisy_physical() if kind == "nonlinear" else LinearParams(sensors=NOISY)
    plant = make_plant(kind, params, seed=seed)
    first_reading = (plant.position_counts, plant.force_count)
    first = _record(plant, DUTIES)
    # change what the fixture may change, then reset
    plant.set_payload_kg(3.0)
    plant.set_clamped(True)
    plant.set_supply_pa(500_000.0)
    _record(plant, [255] * 10)
    plant.reset()
    assert (plant.position_counts, plant.force_count) == first_reading
    assert _record(plant, DUTIES) == first
    if seed is not None:  # and a new plant of the same seed gives the same
        assert _record(make_plant(kind, params, seed=seed), DUTIES) == first


def test_reset_restores_the_fixture_settings_of_the_parameters() -> None:
    plant = make_plant("nonlinear")
    plant.set_payload_kg(3.0)
    plant.set_clamped(True)
    plant.set_supply_pa(400_000.0)
    plant.reset()
    assert (plant.payload_kg, plant.clamped, plant.supply_pa) == (0.0, False, PhysicalParams().air.supply_pa)
    assert plant.time_s == 0.0


@pytest.mark.parametrize(
    ("name", "mounting", "direction"),
    [
        ("horizontal", Mounting.HORIZONTAL, 0.0),
        ("vertical", Mounting.VERTICAL_ROD_DOWN, 1.0),
        ("vertical_rod_up", Mounting.VERTICAL_ROD_UP, -1.0),
    ],
)
def test_both_plants_report_their_mounting(name: str, mounting: Mounting, direction: float) -> None:
    physical = dataclasses.replace(PhysicalParams(), mechanics=MechanicsParams(mounting=name))
    assert make_plant("nonlinear", physical).mounting is mounting
    assert make_plant("linear", LinearParams(mounting=name)).mounting is mounting
    assert gravity_direction(mounting) == direction
    assert int(mounting) == {"horizontal": 0, "vertical": 1, "vertical_rod_up": 2}[name]  # fixture codes


def test_mounting_defaults_to_horizontal_and_a_bad_one_is_refused() -> None:
    assert make_plant("linear").mounting is Mounting.HORIZONTAL
    with pytest.raises(InvalidParameterError, match="mounting"):
        LinearParams(mounting="diagonal")


def test_both_plants_share_the_sensor_path_of_the_base_class() -> None:
    for kind in ("nonlinear", "linear"):
        plant = make_plant(kind)
        assert isinstance(plant, PlantBase) and isinstance(plant, Plant)
        for name in ("position_counts", "force_count", "mounting", "reset"):
            assert name not in type(plant).__dict__, f"{kind} plant redefines {name}"


def test_the_friction_model_is_chosen_by_name_and_unknown_names_are_refused() -> None:
    assert "stribeck" in FRICTION_MODELS
    with pytest.raises(InvalidParameterError, match=r"friction\.model"):
        FrictionParams(model="lugre-typo")


def test_stribeck_model_force_follows_its_formula() -> None:
    fp = FrictionParams(static_n=6.0, coulomb_n=4.0, stribeck_velocity_mm_s=10.0, viscous_n_s_m=40.0)
    model = make_friction(fp)
    assert model.sliding_n(0.0) == pytest.approx(6.0)
    assert model.sliding_n(0.01) == pytest.approx(4.0 + 2.0 * 2.718281828459045**-1)
    assert model.sliding_function()(0.01) == model.sliding_n(0.01)
    # sliding: against the motion, plus viscous
    assert model.force_n(0.1, 50.0) == pytest.approx(-(4.0 + 2.0 * 2.718281828459045**-100) - 4.0)
    assert model.force_n(-0.1, 0.0) == pytest.approx(+(4.0 + 2.0 * 2.718281828459045**-100) + 4.0)
    # at rest: holds up to the breakaway force, then the breakaway force against the net force
    assert model.sticks(5.9) and model.force_n(0.0, 5.9) == -5.9
    assert not model.sticks(-6.1) and model.force_n(0.0, -6.1) == 6.0


def test_the_ode_and_the_plant_use_the_same_friction_model() -> None:
    params = PhysicalParams()
    assert type(PlantOde(params).friction) is type(make_plant("nonlinear", params).friction)  # type: ignore[attr-defined]


def _plant_imports(path: Path) -> set[str]:
    """Modules of emulator.plant that ``path`` imports (anywhere in the file)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "emulator.plant":
                found.update(alias.name for alias in node.names if (PLANT_DIR / f"{alias.name}.py").exists())
            elif node.module.startswith("emulator.plant."):
                found.add(node.module.removeprefix("emulator.plant."))
        elif isinstance(node, ast.Import):
            found.update(
                a.name.removeprefix("emulator.plant.")
                for a in node.names
                if a.name.startswith("emulator.plant.")
            )
    return found


def test_the_plant_modules_import_each_other_without_a_cycle() -> None:
    graph = {p.stem: _plant_imports(p) for p in PLANT_DIR.glob("*.py") if p.stem != "__init__"}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        if state.get(node) == 2:
            return
        assert state.get(node) != 1, f"import cycle: {' -> '.join([*trail, node])}"
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, [*trail, node])
        state[node] = 2

    for module in sorted(graph):
        visit(module, [])
    assert "physical_params" in graph["params"] and "params" not in graph["physical_params"]


def test_no_plant_module_imports_the_emulator_constants_module() -> None:
    for path in PLANT_DIR.glob("*.py"):
        assert "emulator.constants" not in path.read_text(encoding="utf-8"), path.name


TOY_MODEL = '''

@register
class ToyGlueFriction(FrictionModel):
    """A toy: glue that no pressure force breaks, so the rod never moves."""

    name = "toy_glue"

    def __init__(self, params: FrictionParams) -> None:
        super().__init__(params)
        self.breakaway_n = 1e9

    def sliding_n(self, speed_m_s: float) -> float:
        return 1e9
'''

TOY_RUN = """
import json
from emulator.plant import load_params, make_plant
from emulator.plant.ode import PlantOde
params = load_params("plant.toml")
plant = make_plant("nonlinear", params)
start = plant.position_mm
for _ in range(100):
    plant.step(255)
print(json.dumps({"moved_mm": plant.position_mm - start, "force_n": plant.force_n,
                  "ode_model": PlantOde(params).friction.name}))
"""


def test_a_friction_model_added_to_friction_py_alone_runs_in_the_plant(tmp_path: Path) -> None:
    # the recipe of emulator/plant/friction.py: one class in that file, selected by the parameter file
    for package in ("emulator", "protocol"):
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    with (tmp_path / "emulator" / "plant" / "friction.py").open("a", encoding="utf-8") as fh:
        fh.write(TOY_MODEL)
    (tmp_path / "plant.toml").write_text(
        'kind = "nonlinear"\n[friction]\nmodel = "toy_glue"\n', encoding="utf-8"
    )
    (tmp_path / "run.py").write_text(textwrap.dedent(TOY_RUN), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run(
        [sys.executable, "run.py"], cwd=tmp_path, env=env, capture_output=True, text=True, check=True
    )
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["moved_mm"] == 0.0  # the toy's glue held the rod ...
    assert result["force_n"] > 100.0  # ... against the full force of the chamber
    assert result["ode_model"] == "toy_glue"
