"""A task's identity, and the timeout that holds even against code that swallows a cancellation."""

from __future__ import annotations

import asyncio
import contextlib
import time

import pytest

from bench.sweep.spec import Criterion
from bench.sweep.tasks import _within, code_version, task_id


def test_a_task_id_changes_with_what_decides_the_result_and_only_with_that() -> None:
    campaign = {"campaign": {"name": "x", "seed": 1}, "gains": {"position": {"psi": 0.95}}}
    crit = (Criterion("pstep.settling_s", None, 1.5),)
    base = task_id(campaign, crit, "failed", "1+abc", "1.0.0")
    assert base == task_id({**campaign}, crit, "failed", "1+abc", "1.0.0")
    changed = [
        task_id({**campaign, "gains": {"position": {"psi": 0.9}}}, crit, "failed", "1+abc", "1.0.0"),
        task_id({**campaign, "campaign": {"name": "x", "seed": 2}}, crit, "failed", "1+abc", "1.0.0"),
        task_id(campaign, (Criterion("pstep.settling_s", None, 1.0),), "failed", "1+abc", "1.0.0"),
        task_id(campaign, crit, "all", "1+abc", "1.0.0"),
        task_id(campaign, crit, "failed", "1+abd", "1.0.0"),
        task_id(campaign, crit, "failed", "1+abc", "1.0.1"),
    ]
    assert len({base, *changed}) == 7
    assert code_version() == code_version() and "+" in code_version()


async def stubborn(log: list[str]) -> str:
    """Like a clean-up that awaits a cancelled child inside suppress(CancelledError): the first
    cancellation is swallowed, and the work goes on."""
    child = asyncio.ensure_future(asyncio.sleep(10))
    try:
        await asyncio.sleep(10)
    except asyncio.CancelledError:
        log.append("swallowed")
    child.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await child
    await asyncio.sleep(10)  # goes on as if nothing happened: only a second cancellation stops it
    return "finished"


def test_the_timeout_stops_a_task_that_swallows_its_cancellation() -> None:
    log: list[str] = []

    async def run() -> None:
        await _within(stubborn(log), 0.2)

    t0 = time.monotonic()
    with pytest.raises(TimeoutError):
        asyncio.run(run())
    assert log == ["swallowed"] and time.monotonic() - t0 < 2.0


def test_a_task_within_its_timeout_returns_its_result() -> None:
    async def quick() -> int:
        await asyncio.sleep(0.01)
        return 7

    assert asyncio.run(_within(quick(), 5.0)) == 7
