"""The campaign findings of a first use as a new user would make it, each run the way a user runs it
(``python -m bench campaign ...`` on this checkout): the experiment kinds' reference, ``--plant-params``
and plant parameter files, no results folder left by a start that recorded nothing, a fast ``check``, bad
files refused with the file, the key and the reason, and a lossy link named as such."""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from helpers.processes import ENV, ROOT, bench_argv, emulator_process

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.client import BoardClient
from bench.errors import NoAnswer
from bench.experiments.kinds import KINDS
from bench.store import RunStore

TIMEOUT_S = 300

SHORT = """
[campaign]
name = "short"
seed = 1
{columns}
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 60.0
settle_s = 0.5
pre_s = 0.2
duration_s = 1.0
"""
EXPERIMENT_COLUMN = '[columns.experiment]\nplant = "nonlinear"\nregisters = { PWM_DEADZONE = 41 }\n'
SIMULATION_COLUMN = (
    '[columns.simulation]\nplant = "linear"\nregisters = { PWM_DEADZONE = 0, FORCE_LIMIT = 0 }\n'
)
BORE_20 = 'kind = "nonlinear"\n[cylinder]\nbore_mm = 20.0\n'


def bench(*args: str, timeout: float = TIMEOUT_S) -> Any:
    return subprocess.run(
        bench_argv(*args), env=ENV, capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def run_plant(out: Path, column: str) -> dict[str, Any]:
    """The plant parameters a completed run of ``column`` ran with (its database's metadata)."""
    (db,) = (out / "runs" / column).glob("pstep.r1.db")
    with RunStore.open(db) as store:
        (info,) = store.runs()
        assert info.status == "completed"
        return dict(info.metadata["plant_params"])


def test_campaign_kinds_describes_every_kind_from_the_kind_objects() -> None:
    listed = json.loads(bench("campaign", "kinds", "--json").stdout)
    assert [k["name"] for k in listed["kinds"]] == list(KINDS)
    for entry in listed["kinds"]:
        kind = KINDS[entry["name"]]
        assert entry["doc"] == kind.doc and [p["name"] for p in entry["params"]] == list(kind.params)
        for p in entry["params"]:
            spec = kind.params[p["name"]]
            assert (p["unit"], p["minimum"], p["maximum"], p["required"]) == (
                spec.unit,
                spec.minimum,
                spec.maximum,
                spec.default is None,
            )
            assert p["required"] or p["default"] == (
                list(spec.default) if isinstance(spec.default, tuple) else spec.default
            )
    text = bench("campaign", "kinds").stdout
    for name, kind in KINDS.items():
        block = text.split(f"\n{name}\n", 1)[1].split("\n\n", 1)[0]
        for p in kind.params.values():
            assert re.search(rf"^  {p.name} .*{re.escape(p.unit)}", block, flags=re.M), (name, p.name)
    # the page in docs/ is the command's own output
    markdown = bench("campaign", "kinds", "--markdown")
    assert markdown.returncode == 0
    assert (ROOT / "docs" / "campaign-kinds.md").read_text() == markdown.stdout


def test_campaign_run_takes_plant_params(tmp_path: Path) -> None:
    campaign = write(tmp_path / "c.toml", SHORT.format(columns=SIMULATION_COLUMN + EXPERIMENT_COLUMN))
    plant = write(tmp_path / "cylinder.toml", BORE_20)
    out = tmp_path / "out"
    done = bench("campaign", "run", str(campaign), "--plant-params", str(plant), "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    assert run_plant(out, "experiment")["cylinder"]["bore_mm"] == 20.0  # the nonlinear column runs it
    assert run_plant(out, "simulation") == {}  # the linear one is another kind of plant
    # resume runs what is missing on the same plant, from the results folder's copy of the file
    plant.unlink()
    (out / "runs" / "experiment" / "pstep.r1.db").rename(
        out / "runs" / "experiment" / "pstep.r1.interrupted-9.db"
    )
    done = bench("campaign", "resume", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    assert run_plant(out, "experiment")["cylinder"]["bore_mm"] == 20.0
    # a file that no column would use is refused before anything is written
    linear = write(tmp_path / "linear.toml", 'kind = "linear"\n')
    only_experiment = write(tmp_path / "e.toml", SHORT.format(columns=EXPERIMENT_COLUMN))
    done = bench(
        "campaign", "run", str(only_experiment), "--plant-params", str(linear), "--out", str(tmp_path / "o2")
    )
    assert done.returncode == 2 and f"{linear}: kind: describes a 'linear' plant" in done.stderr
    assert not (tmp_path / "o2").exists()


def test_a_column_plant_params_may_be_a_file_relative_to_the_campaign(tmp_path: Path) -> None:
    column = EXPERIMENT_COLUMN + 'plant_params = "cylinders/bore20.toml"\n'
    campaign = write(tmp_path / "campaigns" / "c.toml", SHORT.format(columns=column))
    write(tmp_path / "campaigns" / "cylinders" / "bore20.toml", BORE_20)
    assert bench("campaign", "check", str(campaign)).returncode == 0
    out = tmp_path / "out"
    done = bench("campaign", "run", str(campaign), "--out", str(out))  # run from another folder (ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    assert run_plant(out, "experiment")["cylinder"]["bore_mm"] == 20.0
    # a file of the other kind of plant, or with a bad parameter, is refused naming the column's key
    write(tmp_path / "campaigns" / "cylinders" / "bore20.toml", 'kind = "linear"\n')
    done = bench("campaign", "check", str(campaign))
    assert (
        done.returncode == 2
        and f"{campaign}: columns.experiment.plant_params: plant parameter file" in done.stderr
    )
    write(tmp_path / "campaigns" / "cylinders" / "bore20.toml", "[cylinder]\nbore_mmm = 20.0\n")
    done = bench("campaign", "check", str(campaign))
    assert done.returncode == 2 and "bore_mmm" in done.stderr, done.stderr


def test_a_refused_or_busy_run_leaves_no_campaign_json(tmp_path: Path) -> None:
    campaign = write(tmp_path / "c.toml", SHORT.format(columns=EXPERIMENT_COLUMN))
    out = tmp_path / "out"
    done = bench(
        "campaign", "run", str(campaign), "--port", str(tmp_path / "no-such-port"), "--out", str(out)
    )
    assert done.returncode == 1 and "not found" in done.stderr
    assert not out.exists()
    with emulator_process(("--tcp", "0")) as info:
        url = info["tcp"]

        async def while_held() -> Any:  # another host holds the bridge: the port is busy
            async with await BoardClient.connect(url) as holder:
                run = asyncio.create_task(
                    asyncio.to_thread(
                        bench, "campaign", "run", str(campaign), "--port", url, "--out", str(out)
                    )
                )
                while not run.done():  # a command holds the bridge (a read only observes)
                    await holder.write(0x10, {"MODE": 0})
                    await asyncio.sleep(0.2)
                return await run

        done = asyncio.run(while_held())
        assert done.returncode == 1 and "is busy" in done.stderr, done.stderr[-2000:]
        assert not out.exists()
        done = bench("campaign", "run", str(campaign), "--port", url, "--out", str(out))  # the retry
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((out / "campaign.json").read_text())["port"] == url
    assert run_plant(out, "experiment") == {}


def test_campaign_check_paper_imports_no_signal_processing_or_plotting() -> None:
    # the designed gain banks are placed with numpy alone: scipy.signal (two thirds of the command's time),
    # python-control and matplotlib stay out of a check
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "bench", "campaign", "check", "paper"],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        cwd=ROOT,
    )
    assert done.returncode == 0 and done.stdout.strip().endswith("valid")
    imported = {
        line.rsplit("|", 1)[1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")
    }
    assert "bench.campaign.loader" in imported
    assert not {
        m for m in imported if m.split(".")[0] in {"control", "matplotlib"} or m.startswith("scipy.signal")
    }


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        (
            '[campaign]\nname = "x"\n[device]\nX = ' + "[" * 50_000 + "]" * 50_000 + "\n",
            "device.X",
            "nested more than 16",
        ),
        (
            '[campaign]\nname = "x"\n[device]\nX = ' + "{a = " * 5_000 + "1" + "}" * 5_000 + "\n",
            "device.X",
            "nested more",
        ),
        (
            SHORT.format(columns=EXPERIMENT_COLUMN).replace('name = "short"', f'name = "{"a" * 300}"'),
            "campaign.name",
            "300 characters long",
        ),
    ],
    ids=["arrays-50000-deep", "tables-5000-deep", "name-300-characters"],
)
def test_a_bad_campaign_file_is_refused_with_file_key_and_reason(
    tmp_path: Path, text: str, key: str, reason: str
) -> None:
    path = write(tmp_path / "bad.toml", text)
    for action in (("check",), ("run", "--out", str(tmp_path / "out"))):
        done = bench("campaign", action[0], str(path), *action[1:], timeout=60)
        assert done.returncode == 2, done.stderr[-2000:]
        assert f"{path}: {key}: " in done.stderr and reason in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_results_folder_name_too_long_is_refused(tmp_path: Path) -> None:
    campaign = write(tmp_path / "c.toml", SHORT.format(columns=EXPERIMENT_COLUMN))
    out = tmp_path / ("d" * 300)
    done = bench("campaign", "run", str(campaign), "--out", str(out), timeout=60)
    assert (
        done.returncode == 2
        and f"{out}: cannot be used as the results folder: File name too long" in done.stderr
    )


def test_a_lossy_link_is_named_a_link_losing_frames(tmp_path: Path) -> None:
    campaign = write(tmp_path / "c.toml", SHORT.format(columns=EXPERIMENT_COLUMN))
    with emulator_process(("--tcp", "0")) as info:
        url = info["tcp"]

        async def lossy() -> None:  # one byte in twenty lost, both ways (the emulator's link faults)
            async with await BoardClient.connect(url) as client:
                # the faults apply from this write on, to its reply too: a reply lost on every retry
                # still leaves the link lossy, as wanted
                with contextlib.suppress(NoAnswer):
                    await client.set_link_faults(drop_ppm=50_000)

        asyncio.run(lossy())
        done = bench("campaign", "run", str(campaign), "--port", url, "--out", str(tmp_path / "out"))
    assert done.returncode == 1
    error = done.stderr.strip().splitlines()[-1]
    assert "the link is losing frames" in error and "is this a pneumo-hil board" not in error, error
    damaged = int(re.search(r"(\d+) frames received damaged", error).group(1))
    assert damaged > 0
    # Not one byte in ten: an 8-byte identify request then arrives whole only 43 % of the time, so about
    # one campaign in fifty had all eight attempts lost on the way in, no frame came back to count as
    # damaged, and the host rightly could not tell a lossy link from no board. At one in twenty that is
    # about one in 2,500 (each attempt: request lost 34 %, or its reply's end delimiter lost 3 %).
    # The link may let the first requests through by chance (at one byte in twenty, a request and its
    # reply get through about one attempt in twelve) and fail later, after the valve calibration made the
    # folder: then it is kept (nothing logged is lost), and nothing in it claims a completed run
    out = tmp_path / "out"
    if out.exists():
        assert not any(ResultsDir(out).completed(run) for run in load_campaign(campaign).runs())
