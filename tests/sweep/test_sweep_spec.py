"""Sweep files are validated once, at the edge: a bad one is refused naming the key and the reason, with
exit code 2, and nothing is written; a good one is drawn and addresses the campaign as documented."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from sweep_helpers import REPO, SHORT_CAMPAIGN, child_env, sweep_file

from bench.cli import main
from bench.sweep.errors import SweepError
from bench.sweep.spec import load_sweep

GOOD = """
sampler = "lhs"
samples = 8
seed = 2
[[parameter]]
name = "plant.friction.viscous_n_s_m"
distribution = "uniform"
low = 45.0
high = 150.0
[[criterion]]
metric = "pstep.settling_s"
max = 1.5
"""

PARAM = '[[parameter]]\nname = "{name}"\n{rest}\n'

BAD: list[tuple[str, str, str]] = [
    # (what is wrong, the sweep file's body, words the error must hold)
    (
        "unknown plant parameter",
        'sampler = "random"\nsamples = 2\n'
        + PARAM.format(name="plant.friction.viscus", rest="low = 1.0\nhigh = 2.0\ndistribution = 'uniform'"),
        "parameter[0].name: plant.friction.viscus: the nonlinear plant has no parameter",
    ),
    (
        "unknown section",
        'sampler = "random"\nsamples = 2\n' + PARAM.format(name="valve.delay", rest="values = [1.0]"),
        "parameter[0].name: unknown section 'valve'",
    ),
    (
        "unknown register",
        'sampler = "random"\nsamples = 2\n' + PARAM.format(name="registers.NO_SUCH", rest="values = [1.0]"),
        "parameter[0].name: registers.NO_SUCH: no actuator register",
    ),
    (
        "a register the plans own",
        'sampler = "random"\nsamples = 2\n' + PARAM.format(name="registers.MODE", rest="values = [1]"),
        "is set by the experiment plans",
    ),
    (
        "a bank the campaign does not design",
        'sampler = "random"\nsamples = 2\n' + PARAM.format(name="gains.force.psi", rest="values = [0.9]"),
        "does not design [gains.force]",
    ),
    (
        "unknown distribution",
        'sampler = "random"\nsamples = 2\n'
        + PARAM.format(
            name="plant.friction.viscous_n_s_m", rest="distribution = 'gauss'\nlow = 1.0\nhigh = 2.0"
        ),
        "parameter[0].distribution: unknown distribution 'gauss'",
    ),
    (
        "empty range",
        'sampler = "random"\nsamples = 2\n'
        + PARAM.format(
            name="plant.friction.viscous_n_s_m", rest="distribution = 'uniform'\nlow = 90.0\nhigh = 40.0"
        ),
        "parameter[0].high: must be > low 90",
    ),
    (
        "a range the plant refuses",
        'sampler = "random"\nsamples = 4\n'
        + PARAM.format(name="plant.cylinder.rod_mm", rest="distribution = 'uniform'\nlow = 5.0\nhigh = 30.0"),
        "parameter[0]: the range reaches a value that is refused",
    ),
    (
        "a psi outside (0, 1)",
        'sampler = "grid"\n' + PARAM.format(name="gains.position.psi", rest="values = [0.9, 1.2]"),
        "parameter[0]: the range reaches a value that is refused, at point 1",
    ),
    (
        "a register value out of range",
        'sampler = "grid"\n' + PARAM.format(name="registers.PWM_DEADZONE", rest="values = [40, 900]"),
        "at point 1 (registers.PWM_DEADZONE = 900): registers.PWM_DEADZONE: OUT_OF_RANGE",
    ),
    (
        "a fractional coincidence point",
        'sampler = "random"\nsamples = 2\n'
        + PARAM.format(name="gains.position.n", rest="distribution = 'uniform'\nlow = 1.0\nhigh = 3.0"),
        "the coincidence point n takes whole numbers",
    ),
    (
        "a Sobol count that is not a power of two",
        'sampler = "sobol"\nsamples = 6\n'
        + PARAM.format(
            name="plant.friction.viscous_n_s_m", rest="distribution = 'uniform'\nlow = 45.0\nhigh = 90.0"
        ),
        "sweep.samples: Sobol points are balanced only for a power of 2: use 4 or 8",
    ),
    (
        "a grid of a uniform parameter without levels",
        'sampler = "grid"\n'
        + PARAM.format(
            name="plant.friction.viscous_n_s_m", rest="distribution = 'uniform'\nlow = 45.0\nhigh = 90.0"
        ),
        "parameter[0].levels: a grid needs the number of points",
    ),
    (
        "a criterion on no run of the sweep",
        'sampler = "grid"\n'
        + PARAM.format(name="plant.friction.viscous_n_s_m", rest="values = [60.0]")
        + '[[criterion]]\nmetric = "fstep.settling_s"\nmax = 1.0\n',
        "criterion[0].metric: 'fstep.settling_s' names no run of the sweep",
    ),
    (
        "an unknown key",
        'sampler = "grid"\nworkers = 4\n'
        + PARAM.format(name="plant.friction.viscous_n_s_m", rest="values = [60.0]"),
        "sweep.workers: unknown key",
    ),
    (
        "no parameter",
        'sampler = "random"\nsamples = 2\n',
        "parameter: at least one [[parameter]] is needed",
    ),
]


@pytest.mark.parametrize(("what", "body", "words"), BAD, ids=[b[0] for b in BAD])
def test_a_bad_sweep_file_is_refused_naming_key_and_reason(
    tmp_path: Path, what: str, body: str, words: str
) -> None:
    path = sweep_file(tmp_path, body)
    with pytest.raises(SweepError) as info:
        load_sweep(path)
    assert words in str(info.value)
    assert str(path) in str(info.value)


def test_sweep_run_on_a_bad_file_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = sweep_file(tmp_path, BAD[0][1])
    out = tmp_path / "out"
    assert main(["sweep", "run", str(path), "--out", str(out)]) == 2
    assert "parameter[0].name" in capsys.readouterr().err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_a_criterion_on_a_metric_the_run_lacks_is_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    body = 'sampler = "grid"\n' + PARAM.format(name="plant.friction.viscous_n_s_m", rest="values = [60.0]")
    path = sweep_file(tmp_path, body + '[[criterion]]\nmetric = "pstep.setling_s"\nmax = 1.0\n')
    out = tmp_path / "out"
    assert main(["sweep", "run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "criterion[0].metric: run pstep has no metric 'pstep.setling_s'" in err
    assert "pstep.settling_s" in err  # the metrics it has are listed
    assert not out.exists()


def test_a_good_sweep_addresses_the_campaign_as_documented(tmp_path: Path) -> None:
    body = """
    sampler = "grid"
    column = "experiment"
    experiments = ["pstep", "fstep"]
    [[parameter]]
    name = "plant.cylinder.bore_mm"
    values = [12.0, 20.0]
    [[parameter]]
    name = "registers.PWM_DEADZONE"
    values = [35]
    [[parameter]]
    name = "gains.position.observer_poles[1]"
    values = [0.1]
    [[parameter]]
    name = "gains.position.n"
    distribution = "integer"
    low = 2
    high = 3
    """
    text = sweep_file(tmp_path, body).read_text().replace('experiments = ["pstep"]\n', "", 1)
    path = tmp_path / "g.toml"
    path.write_text(text)
    spec = load_sweep(path)
    assert spec.tasks == 4 and spec.experiments == ("pstep", "fstep")
    assert [p.nominal for p in spec.parameters] == [16.0, 41, 0.04, 2]
    data = spec.task_campaign(3)
    assert list(data["columns"]) == ["experiment"]
    col = data["columns"]["experiment"]
    assert col["plant_params"] == {"cylinder": {"bore_mm": 20.0}}
    assert col["registers"]["PWM_DEADZONE"] == 35
    assert data["gains"]["position"]["observer_poles"] == [0.05, 0.1, 0.001]
    assert data["gains"]["position"]["n"] == 3
    assert data["campaign"]["seed"] == spec.seeds[3]
    assert [e["name"] for e in data["experiment"]] == ["pstep", "fstep"]
    # the base campaign is unchanged
    assert spec.campaign_data["gains"]["position"]["observer_poles"] == [0.05, 0.04, 0.001]
    assert spec.default_timeout_s == spec.timeout_s > spec.task_device_s()


def test_sweep_check_prints_the_points_without_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    path = sweep_file(tmp_path, GOOD)
    assert main(["sweep", "check", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["tasks"] == 8 and len(out["points"]) == 8 and len(set(out["seeds"])) == 8
    assert all(45.0 <= p[0] <= 150.0 for p in out["points"])
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_the_campaign_command_imports_neither_dask_nor_pyarrow() -> None:
    code = textwrap.dedent(
        f"""
        import sys
        from bench.cli import main
        code = main(["campaign", "check", "{SHORT_CAMPAIGN}"])
        loaded = [m for m in ("dask", "distributed", "pyarrow") if m in sys.modules]
        print(code, loaded)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=child_env(), capture_output=True, text=True
    )
    assert out.stdout.strip().splitlines()[-1] == "0 []", out.stderr


def test_sweep_commands_name_the_extra_when_it_is_missing(tmp_path: Path) -> None:
    path = sweep_file(tmp_path, GOOD)
    code = textwrap.dedent(
        f"""
        import sys
        sys.modules["pyarrow"] = None  # as if not installed: importing it raises ImportError
        from bench.cli import main
        sys.exit(main(["sweep", "run", "{path}", "--out", "{tmp_path / "out"}"]))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=child_env(), capture_output=True, text=True
    )
    assert out.returncode == 2
    assert "the sweep commands need the 'sweep' extra (pyarrow is not installed)" in out.stderr
    assert "pip install 'pneumo-hil[sweep]'" in out.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", ["robustness", "design"])
def test_a_built_in_sweep_is_checked_by_name_from_any_folder(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    monkeypatch.chdir(tmp_path)
    assert main(["sweep", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert Path(listed[name]).is_file()
    assert main(["sweep", "check", name, "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["sweep"] == name and out["tasks"] == len(out["points"]) > 1
    assert list(tmp_path.iterdir()) == []


def test_an_unknown_sweep_name_names_the_built_in_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "check", "robustnes"]) == 2
    err = capsys.readouterr().err
    assert "no sweep file 'robustnes'" in err and "built-in: design, robustness" in err
