"""docs/architecture.md, "Add an experiment kind": one new module in bench/experiments/kinds/ of a copy of
the package, and a campaign runs it and reports it, with no other edit."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TOY_KIND = '''"""A toy kind: hold a position, then drive the valves open loop at a fixed PWM for a while."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from bench.experiments import registers as reg
from bench.experiments.common import PRE, SETTLE, hold_position, position_param, register_param, seconds_param
from bench.experiments.common import ticks as to_ticks
from bench.experiments.kind import ExperimentKind, Params
from bench.experiments.plan import Plan, Record, Write
from bench.report.kinds import KindReport
from protocol.constants import Mode


def _build(p: Params) -> Plan:
    settle, pre = to_ticks(p, "settle_s"), to_ticks(p, "pre_s")
    steps = (
        *hold_position(0, p["start_mm"]),
        Write(settle + pre, {reg.PWM_OPEN_LOOP: p["pwm"], reg.MODE: int(Mode.OPEN_LOOP)}, "push"),
        Write(settle + pre + to_ticks(p, "push_s"), {reg.MODE: int(Mode.IDLE)}, "stop"),
    )
    record = Record(settle, pre + to_ticks(p, "push_s"))
    return Plan("toy_push", steps, record, MappingProxyType(dict(p)))


def _check(p: Params) -> None:
    return None


def _summarize(run: Any, context: Any) -> dict[str, Any]:
    return {"travel_mm": float(run.position_mm[-1] - run.position_mm[0])}


def _describe(summary: Any) -> str:
    return f"toy push travelled {summary['travel_mm']:.1f} mm"


def _figures(runs: Any, experiment: str, out: Any, context: Any) -> list:
    from bench.report import figures

    path = figures.response_overlay(runs, experiment, "position", "Toy push", out / "fig_toy_push.png")
    return [] if path is None else [(path, "Toy push: the rod driven open loop")]


TOY_PUSH = ExperimentKind(
    name="toy_push",
    doc="Hold start_mm, then PWM_OPEN_LOOP = pwm for push_s.",
    params={
        "start_mm": position_param("start_mm", "position held first"),
        "pwm": register_param("pwm", reg.PWM_OPEN_LOOP, "PWM", "open-loop duty"),
        "push_s": seconds_param("push_s", "how long the valves are driven", minimum=0.01),
        "pre_s": PRE,
        "settle_s": SETTLE,
    },
    build=_build,
    check=_check,
    quantity="position",
    report=KindReport(_summarize, _describe, _figures),
)

KINDS = (TOY_PUSH,)
'''

CAMPAIGN = """
[campaign]
name = "toy"
description = "the toy kind"
board = 0x10
seed = 3

[columns.experiment]
plant = "nonlinear"

[device]
WATCHDOG_MS = 500

[[experiment]]
name = "push"
kind = "toy_push"
start_mm = 60.0
pwm = 120
push_s = 0.3
pre_s = 0.2
settle_s = 0.5
"""


def test_a_new_kind_is_one_module_and_appears_in_the_report(tmp_path: Path) -> None:
    copy = tmp_path / "pkg"
    for package in ("protocol", "bench", "emulator"):
        shutil.copytree(ROOT / package, copy / package, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "bench" / "experiments" / "kinds" / "toy_push.py").write_text(TOY_KIND)  # the one new file
    campaign = tmp_path / "toy.toml"
    campaign.write_text(CAMPAIGN)
    env = {**os.environ, "PYTHONPATH": str(copy)}
    result = subprocess.run(
        [sys.executable, "-m", "bench", "campaign", "run", str(campaign), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=240,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = (tmp_path / "out" / "report.md").read_text()
    assert "toy push travelled" in report
    assert (
        "Toy push: the rod driven open loop" in report
        and (tmp_path / "out" / "figures" / "fig_toy_push.png").is_file()
    )
    travelled = float(report.split("toy push travelled ")[1].split(" mm")[0])
    assert travelled > 5.0  # PWM 120 for 0.3 s moves the rod out
