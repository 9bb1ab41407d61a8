"""Campaign files are validated before anything moves; errors name the file, the key and the reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.campaign.errors import CampaignError
from bench.campaign.loader import load_campaign
from bench.errors import UsageError
from protocol.registers import by_name
from protocol.values import to_raw

REPO = Path(__file__).resolve().parents[2]

BASE = """
[campaign]
name = "t"
[columns.simulation]
plant = "linear"
[columns.experiment]
plant = "nonlinear"
[device]
CONTROL_LAW = "offset_free"
[[experiment]]
name = "step"
kind = "position_step"
start_mm = 50.0
target_mm = 100.0
duration_s = 3.0
"""


DESIGNED = """
[gains.position]
a = [-1.932, 1.09, -0.1577]
b = [0.001269, 0.0004517, -0.0003498]
psi = 0.95
n = 2
observer_poles = [0.05, 0.04, 0.001]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    return path


def test_the_paper_campaign_is_valid_and_covers_the_papers_set() -> None:
    spec = load_campaign(REPO / "bench" / "campaigns" / "paper.toml")
    kinds = {e.kind for e in spec.experiments}
    assert kinds == {
        "position_step",
        "position_multistep",
        "force_step",
        "force_multistep",
        "compliance",
        "compliance_mass",
        "ident_square",
        "ident_prbs",
        "position_step_sweep",
        "force_step_sweep",
    }
    assert [c.name for c in spec.columns] == ["simulation", "experiment", "paper_law"]
    assert [c.plant for c in spec.columns] == ["linear", "nonlinear", "nonlinear"]
    mass = [r for r in spec.runs() if r.experiment.kind == "compliance_mass"]
    assert sorted(r.params["ks_n_per_mm"] for r in mass if r.column == "experiment") == [0.5, 1.0, 2.0]
    assert {r.column for r in mass} == {"experiment", "paper_law"}
    # the sweeps cover both directions and three amplitudes each
    steps = {r.params["step_mm"] for r in spec.runs() if r.experiment.kind == "position_step_sweep"}
    assert steps == {20.0, -20.0, 50.0, -50.0, 80.0, -80.0}
    forces = {r.params["step_n"] for r in spec.runs() if r.experiment.kind == "force_step_sweep"}
    assert forces == {30.0, -30.0, 60.0, -60.0, 90.0, -90.0}
    assert spec.report.table1_sweep and spec.report.table2_sweep and spec.report.compliance
    assert all(r.plant_params == {"mechanics": {"mounting": "vertical"}} for r in mass)
    assert len(spec.sha256) == 64
    assert spec.device_s() > 300.0


def test_a_minimal_campaign_expands_into_runs_column_by_column(tmp_path: Path) -> None:
    spec = load_campaign(write(tmp_path, BASE.replace('name = "step"', 'name = "step"\nrepeats = 2')))
    assert [r.key for r in spec.runs()] == [
        "simulation/step/r1",
        "simulation/step/r2",
        "experiment/step/r1",
        "experiment/step/r2",
    ]
    assert spec.runs()[0].registers == {"CONTROL_LAW": 1.0}


def test_a_designed_bank_loads_the_papers_gains(tmp_path: Path) -> None:
    """psi, n and the observer poles on eq (6) give the gains the board holds by default (the register
    table's defaults are the paper's design, computed independently in tests/protocol)."""
    registers = load_campaign(write(tmp_path, BASE + DESIGNED)).runs()[0].registers
    for suffix in ("KC1", "KC2", "KC3", "PC", "KOB1", "KOB2", "KOB3", "A1", "C3", "PSI", "N"):
        name = f"POSITION_{suffix}"
        assert to_raw(name, registers[name]) == by_name(name).default, name


def test_a_sweep_runs_once_per_value_with_its_own_file_name(tmp_path: Path) -> None:
    text = BASE + (
        '[[experiment]]\nname = "comp"\nkind = "compliance"\nstart_mm = 50.0\ntarget_mm = 100.0\n'
        'ks_n_per_mm = [2.0, 0.5]\nduration_s = 5.0\ncolumns = ["experiment"]\n'
    )
    runs = [r for r in load_campaign(write(tmp_path, text)).runs() if r.experiment.name == "comp"]
    assert [r.params["ks_n_per_mm"] for r in runs] == [2.0, 0.5]
    assert [r.file_stem for r in runs] == ["comp.ks_n_per_mm-2.r1", "comp.ks_n_per_mm-0.5.r1"]


def sub(old: str, new: str):
    """An edit replacing ``old`` by ``new`` in the base campaign."""
    return lambda t: t.replace(old, new)


KIND = 'kind = "position_step"'

CASES = [
    # (what is changed, the key named, a fragment of the reason)
    (lambda t: t + "\n[bogus]\n", "bogus", "unknown key"),
    (lambda t: t.replace('name = "t"', 'name = "Bad Name"'), "campaign.name", "lower case"),
    (lambda t: t.replace('name = "t"\n', ""), "campaign.name", "required"),
    (lambda t: t.replace('plant = "nonlinear"', 'plant = "quantum"'), "columns.experiment.plant", "one of"),
    (lambda t: t.replace("[columns.experiment]", "[columns.sideways]"), "columns.sideways", "unknown key"),
    (lambda t: t.replace('CONTROL_LAW = "offset_free"', "NOT_A_REG = 1"), "device.NOT_A_REG", "no actuator"),
    (lambda t: t.replace('CONTROL_LAW = "offset_free"', "POSITION = 1.0"), "device.POSITION", "read-only"),
    (lambda t: t.replace('CONTROL_LAW = "offset_free"', "MODE = 2"), "device.MODE", "experiment plans"),
    (lambda t: t.replace('CONTROL_LAW = "offset_free"', "PWM_LIMIT = 300"), "device.PWM_LIMIT", "outside"),
    (lambda t: t.replace('"offset_free"', '"magic"'), "device.CONTROL_LAW", "unknown value"),
    (
        lambda t: t.replace("[device]", "[gains.position]\na = [1.0, 2.0]\n[device]"),
        "gains.position.b",
        "written whole",
    ),
    (
        lambda t: t.replace(
            "[device]",
            "[gains.force]\na = [0.1, 0.1]\nb = [0,0,0]\nkc = [0,0,0]\npc = 1.0\nkob = [0,0,0]\n[device]",
        ),
        "gains.force.a",
        "list of 3",
    ),
    (
        lambda t: t.replace('kind = "position_step"', 'kind = "levitate"'),
        "experiment[0].kind",
        "unknown kind",
    ),
    (lambda t: t.replace("target_mm = 100.0\n", ""), "experiment[0].target_mm", "required"),
    (lambda t: t.replace("target_mm = 100.0", 'target_mm = "far"'), "experiment[0].target_mm", "number"),
    (lambda t: t.replace("target_mm = 100.0", "target_mm = 250.0"), "experiment[0].target_mm", "within"),
    (lambda t: t.replace("target_mm = 100.0", "target_mm = 50.0"), "experiment[0].target_mm", "no step"),
    (lambda t: t.replace("duration_s = 3.0", "duration_s = 3.005"), "experiment[0].duration_s", "ticks"),
    (lambda t: t.replace("duration_s = 3.0", "duration_s = 0.5"), "experiment[0].duration_s", "pre_s"),
    (
        lambda t: t.replace("target_mm = 100.0", "target_mm = [100.0, 120.0]"),
        "experiment[0].target_mm",
        "number",
    ),
    (lambda t: t + "wobble = 3\n", "experiment[0].wobble", "unknown parameter"),
    (
        lambda t: t.replace('kind = "position_step"', 'kind = "position_step"\nrepeats = 0'),
        "experiment[0].repeats",
        "within",
    ),
    (
        lambda t: t.replace('kind = "position_step"', 'kind = "position_step"\ncolumns = ["lab"]'),
        "experiment[0].columns[0]",
        "not a column",
    ),
    (
        lambda t: t.replace('kind = "position_step"', 'kind = "position_step"\nregisters = { KS = 99.0 }'),
        "experiment[0].registers.KS",
        "outside",
    ),
    (
        lambda t: t.replace('kind = "position_step"', 'kind = "position_step"\nplant_params = 3'),
        "experiment[0].plant_params",
        "table",
    ),
    (
        lambda t: (
            t + '[[experiment]]\nname = "step"\nkind = "position_step"\nstart_mm = 1.0\ntarget_mm = 2.0\n'
            "duration_s = 2.0\n"
        ),
        "experiment[1].name",
        "already used",
    ),
    (lambda t: t + '[report]\ntable2 = "step"\n', "report.table2", "needs a force_step"),
    (lambda t: t + '[report]\ntable1 = "nope"\n', "report.table1", "no experiment"),
    (lambda t: t + '[report]\ntable3_metric = "static"\n', "report.table3_metric", "peak deflection read"),
    (lambda t: t + '[report]\ntable1_sweep = "step"\n', "report.table1_sweep", "needs a position_step_sweep"),
    (
        lambda t: (
            t + '[[experiment]]\nname = "m"\nkind = "compliance_mass"\ntarget_mm = 100.0\nks_n_per_mm = 1.0\n'
            "apply_s = 5.0\nremove_s = 4.0\nduration_s = 8.0\n"
        ),
        "experiment[1].remove_s",
        "later than apply_s",
    ),
    (
        lambda t: (
            t + '[[experiment]]\nname = "p"\nkind = "ident_prbs"\nclamp_mm = 100.0\nseed = 5000\nbits = 10\n'
            "duration_s = 2.0\n"
        ),
        "experiment[1].seed",
        "LFSR",
    ),
    (
        lambda t: (
            t + '[[experiment]]\nname = "s"\nkind = "ident_square"\nstart_mm = 100.0\nperiod_s = 1.0\n'
            "amplitude_pwm = 200\noffset_pwm = 100\nduration_s = 2.0\n"
        ),
        "experiment[1].amplitude_pwm",
        "leaves",
    ),
    (
        lambda t: (
            t + '[[experiment]]\nname = "c"\nkind = "compliance"\nstart_mm = 50.0\ntarget_mm = 100.0\n'
            "ks_n_per_mm = [1.0, 1.0]\nduration_s = 5.0\n"
        ),
        "experiment[1].ks_n_per_mm",
        "repeat",
    ),
    (
        lambda t: t + DESIGNED.replace("psi = 0.95", "psi = 0.95\nkc = [1.0, 2.0, 3.0]"),
        "gains.position.kc",
        "computes kc, pc and kob",
    ),
    (
        lambda t: t + DESIGNED.replace("[0.05, 0.04, 0.001]", "[0.05, 0.04, 1.2]"),
        "gains.position.observer_poles",
        "not inside the unit circle",
    ),
    (  # a zero at -3: n = 1 cancels it and the PFC loop (eq 23) diverges
        lambda t: (
            t
            + DESIGNED.replace("[0.001269, 0.0004517, -0.0003498]", "[0.001, 0.003, 0.0]").replace(
                "n = 2", "n = 1"
            )
        ),
        "gains.position",
        "design refused (paper law): PFC loop (eq 23)",
    ),
    (
        lambda t: t + DESIGNED.replace("n = 2\n", ""),
        "gains.position.n",
        "states a, b, psi, n, observer_poles",
    ),
]


@pytest.mark.parametrize(("edit", "key", "reason"), CASES)
def test_errors_name_the_file_the_key_and_the_reason(tmp_path: Path, edit, key: str, reason: str) -> None:
    path = write(tmp_path, edit(BASE))
    with pytest.raises(CampaignError) as info:
        load_campaign(path)
    err = info.value
    assert err.key == key, str(err)
    assert reason in err.reason, str(err)
    assert str(path) in str(err) and key in str(err)
    assert isinstance(err, UsageError)  # the command line maps it to exit code 2


def test_unreadable_files_are_refused_with_the_reason(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match="no such file"):
        load_campaign(tmp_path / "absent.toml")
    with pytest.raises(CampaignError, match="not valid TOML"):
        load_campaign(write(tmp_path, "[campaign\nname = 1"))
    bad = tmp_path / "latin.toml"
    bad.write_bytes(b'[campaign]\nname = "\xe9"\n')
    with pytest.raises(CampaignError, match="UTF-8"):
        load_campaign(bad)
