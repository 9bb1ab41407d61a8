"""Ctrl-C is never lost: the command line's ``asyncio.wait_for`` keeps a cancellation that arrives in the
same loop iteration as the awaited result (Python 3.11's returns the result and drops it)."""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Callable
from typing import Any

import pytest

from bench.cli.common import _wait_for_keeping_cancellation


async def cancelled_as_the_reply_lands(wait_for: Callable[..., Any]) -> str:
    reply: asyncio.Future[int] = asyncio.get_running_loop().create_future()
    task = asyncio.ensure_future(wait_for(reply, 5.0))
    await asyncio.sleep(0)  # the task waits for the reply
    reply.set_result(1)  # the board answers ...
    task.cancel()  # ... in the loop iteration the Ctrl-C arrives
    try:
        return f"returned {await task}"
    except asyncio.CancelledError:
        return "cancelled"


async def test_a_cancellation_with_the_result_in_the_same_iteration_is_kept() -> None:
    assert await cancelled_as_the_reply_lands(_wait_for_keeping_cancellation) == "cancelled"


@pytest.mark.skipif(sys.version_info >= (3, 12), reason="the race is Python 3.11's")
async def test_python_3_11_wait_for_drops_it() -> None:
    assert await cancelled_as_the_reply_lands(asyncio.tasks.wait_for) == "returned 1"


def test_the_replacement_holds_only_while_a_command_runs() -> None:
    from bench.cli.common import keeping_cancellations

    before = asyncio.wait_for
    with keeping_cancellations():
        assert asyncio.wait_for is (_wait_for_keeping_cancellation if sys.version_info < (3, 12) else before)
    assert asyncio.wait_for is before


async def test_timeouts_and_results_are_as_wait_for_s() -> None:
    assert await _wait_for_keeping_cancellation(asyncio.sleep(0, result=7), 1.0) == 7
    assert await _wait_for_keeping_cancellation(asyncio.sleep(0, result=8), None) == 8
    with pytest.raises(TimeoutError):
        await _wait_for_keeping_cancellation(asyncio.sleep(10), 0.01)
    with pytest.raises(TimeoutError):
        await _wait_for_keeping_cancellation(asyncio.sleep(10), 0)
    done: asyncio.Future[int] = asyncio.get_running_loop().create_future()
    done.set_result(9)
    assert await _wait_for_keeping_cancellation(done, 0) == 9
