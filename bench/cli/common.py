"""What every command shares: port options and their session (:mod:`bench.workflows.session`), the exit
codes, strict JSON output, and how a command's coroutine is run (Ctrl-C, a closed output pipe).

Importing this module is cheap (no asyncio, no client, no numerics): ``pneumo-bench --help`` and
``--version`` load only the argument parsers. A command imports what it needs when it runs.

Exit codes (one table, ``README.md``): 0 ok; 1 the device, the link or the system failed; 2 a usage error
or bad input (an option, a file, a value out of range); 130 interrupted (SIGINT) before the work was done.
A command whose output pipe closes (``| head``) stops quietly and ends as a Unix tool does, by SIGPIPE.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import signal
import sys
import time
from collections.abc import AsyncIterator, Callable, Coroutine, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import protocol.constants as constants
from bench.errors import BenchError, UsageError
from bench.launcher import DEFAULT_PLANT, DEFAULT_SEED, PLANTS, launch_emulator
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS, DEFAULT_BAUD
from protocol.meta import EXIT_DEVICE_ERROR, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

if TYPE_CHECKING:
    import asyncio

    from bench.client import BoardClient
    from bench.launcher import EmulatorHandle
    from bench.workflows.session import SessionOptions

PROG = "pneumo-bench"

RECANCEL_S: float = 3.0
"""After Ctrl-C, a command that has not stopped is cancelled again this often: a library that swallowed one
cancellation does not keep it running, and a cleanup (the boards put idle, the emulator stopped, which takes
well under a second) is not cut short."""

FORCED_EXIT_INTERRUPTS: int = 3
"""The third Ctrl-C ends the process at once (exit 130): the boards it held go safe by their watchdogs."""


def build_options(parser: argparse.ArgumentParser, recorded: str) -> None:
    """``--firmware`` and ``--plant-impl``: the builds every built-in emulator a command starts runs
    (:func:`bench.launcher.use_firmware`, :func:`bench.launcher.use_plant_impl`); ``recorded``: where the
    command keeps the choice."""
    parser.add_argument(
        "--firmware",
        metavar="{python,c,avr}",
        help="firmware of every built-in emulator: python (default), c (the C99 build for this machine) or "
        f"avr (the boards' flashable ATmega328P image in simavr); {recorded}",
    )
    parser.add_argument(
        "--plant-impl",
        dest="plant_impl",
        metavar="{python,c}",
        help="what integrates every built-in emulator's physical plant: python (default, the reference) or "
        f"c (the same equations compiled for this machine); {recorded}",
    )


def address(text: str) -> int:
    """argparse type: an I2C address in decimal or 0x hex."""
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an address: {text!r} (use e.g. 0x10 or 16)") from None
    if not 0 <= value <= 0x7F:
        raise argparse.ArgumentTypeError(f"address {text} is outside 0x00..0x7F")
    return value


def speed(text: str) -> str | float:
    """argparse type: ``max`` or a positive speed factor."""
    if text == "max":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"speed must be 'max' or a number, got {text!r}") from None
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"speed must be positive, got {text}")
    return value


def positive_seconds(text: str) -> float:
    """argparse type: a positive, finite number of seconds."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def plant_params_file(text: str) -> str:
    """A ``--plant-params`` path that exists (the emulator checks its content, naming the parameter)."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no such plant parameter file: {text!r}")
    return str(path.resolve())


def register_setting(text: str) -> tuple[str, str]:
    """argparse type of ``--reg NAME=VALUE``: the pair, the name upper-cased (the value is checked against
    the register table later, with the table's message)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, e.g. PWM_DEADZONE=41; got {text!r}")
    return name.strip().upper(), value.strip()


ENUM_REGISTERS: Mapping[str, str] = {
    "MODE": "Mode",
    "CONTROL_LAW": "ControlLaw",
    "EXC_KIND": "ExcitationKind",
}
"""Registers whose value ``--reg`` also takes as a member name of the protocol's enumeration."""


def register_values(pairs: list[tuple[str, str]]) -> dict[str, float]:
    """``--reg`` pairs as engineering values by register name (UsageError for a value that is not a number
    or a member name); the register table checks names and ranges when they are written."""

    values: dict[str, float] = {}
    for name, text in pairs:
        enum_name = ENUM_REGISTERS.get(name)
        member = text.upper().replace("-", "_")
        if enum_name is not None and member in getattr(constants, enum_name).__members__:
            values[name] = float(getattr(constants, enum_name)[member])
            continue
        try:
            value = float(text)
        except ValueError:
            names = ""
            if enum_name is not None:
                members = getattr(constants, enum_name).__members__
                names = f" or one of {', '.join(m.lower() for m in members)}"
            raise UsageError(f"--reg {name}={text}: not a number{names}") from None
        if not math.isfinite(value):
            raise UsageError(f"--reg {name}={text}: not a finite number")
        values[name] = value
    return values


def add_register_argument(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--reg",
        dest="registers",
        metavar="NAME=VALUE",
        type=register_setting,
        action="append",
        default=[],
        help=f"{what} (repeatable; engineering units, e.g. PWM_DEADZONE=41, POSITION_DEADBAND=0.05, "
        "FORCE_LIMIT=0 for off; enumerations by name, e.g. CONTROL_LAW=offset_free)",
    )


def add_port_arguments(parser: argparse.ArgumentParser, *, default_speed: str = "1") -> None:
    """--port/--baud, and how to start the built-in emulator when no --port is given."""
    group = parser.add_argument_group("board connection")
    group.add_argument(
        "--port",
        metavar="URL",
        help="pyserial URL of the board: /dev/ttyUSB0, /dev/pts/N, socket://host:port, "
        "rfc2217://host:port, loop:// "
        "(default: start the built-in emulator on a pty; 'pneumo-bench ports' lists the ports)",
    )
    group.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="baud rate (default %(default)s)")
    emu = parser.add_argument_group("built-in emulator (only without --port)")
    emu.add_argument(
        "--plant",
        choices=PLANTS,
        metavar="PLANT",
        default=DEFAULT_PLANT,
        help="%(choices)s (default %(default)s)",
    )
    emu.add_argument(
        "--plant-params",
        metavar="FILE",
        type=plant_params_file,
        help="plant parameter file (TOML or JSON, docs/plant.md) describing your own cylinder; "
        "'pneumo-emulator --write-plant-template FILE' writes one to start from",
    )
    emu.add_argument("--boards", type=int, default=1, help="actuator boards (default %(default)s)")
    emu.add_argument("--seed", type=int, default=DEFAULT_SEED, help="emulator seed (default %(default)s)")
    emu.add_argument(
        "--speed",
        type=speed,
        default=speed(default_speed),
        help="device time: 1 real time, X accelerated, max lockstep (default %(default)s)",
    )


def add_board_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--board",
        type=address,
        default=DEFAULT_ACTUATOR_ADDRESS,
        help="actuator board address (default 0x%(default)02X)",
    )


def session_options(args: argparse.Namespace) -> SessionOptions:
    """The session that the port options of :func:`add_port_arguments` describe."""
    from bench.workflows.session import EmulatorOptions, SessionOptions

    return SessionOptions(
        port=args.port,
        baudrate=args.baud,
        emulator=EmulatorOptions(
            plant=args.plant,
            boards=args.boards,
            seed=args.seed,
            speed=args.speed,
            plant_params=getattr(args, "plant_params", None),
        ),
    )


@contextlib.asynccontextmanager
async def connected(
    args: argparse.Namespace, *, observer: bool = False
) -> AsyncIterator[tuple[BoardClient, EmulatorHandle | None]]:
    """A client on ``--port``, or on a freshly started built-in emulator (stopped afterwards).

    ``observer``: the command only watches and reads (``monitor``, ``get``, ``info``): on an emulator it
    connects to the emulator's observer endpoint (:mod:`bench.client.observing`), so it never takes the
    boards from the program that holds them, and its client refuses to command.

    The built-in emulator is started first and the client's libraries are imported while it boots (it is
    another process): the command is ready about as soon as the emulator is."""
    import asyncio

    if args.port is not None:
        from bench.workflows.session import open_session

        options = session_options(args)
        if observer:
            from bench.client.observing import observer_target

            options = dataclasses.replace(options, port=observer_target(args.port).url)
        async with open_session(options, observer=observer) as session:
            session.client.on_notice = note
            yield session.client, session.emulator
        return
    plant_params = getattr(args, "plant_params", None)
    starting = asyncio.ensure_future(
        launch_emulator(
            plant=args.plant,
            boards=args.boards,
            seed=args.seed,
            speed=args.speed,
            extra_args=("--plant-params", str(plant_params)) if plant_params else (),
        )
    )
    await asyncio.sleep(0)  # the task spawns the emulator's process before its first wait
    try:
        from bench.workflows.session import SessionOptions, open_session
    except BaseException:
        starting.cancel()
        raise
    handle = await starting
    url = str(handle.info.get("observe") or handle.url) if observer else handle.url
    try:
        async with open_session(SessionOptions(port=url, baudrate=args.baud), observer=observer) as session:
            session.client.on_notice = note
            yield session.client, handle
    finally:
        await handle.stop()


def guarded(action: Callable[[], int], resume_hint: str) -> int:
    """Run ``action``, mapping the bench's errors to exit codes (2 usage, 1 device or cluster) and Ctrl-C
    to 130 with ``resume_hint`` (what is kept and how to continue)."""
    try:
        return action()
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    except BenchError as exc:
        fail(str(exc))
        return EXIT_DEVICE_ERROR
    except KeyboardInterrupt:
        fail(f"interrupted; {resume_hint}")
        return EXIT_INTERRUPTED


def fail(message: str) -> None:
    """One line on stderr, prefixed with the program name."""
    print(f"{PROG}: error: {message}", file=sys.stderr)


def note(message: str) -> None:
    """One informational line on stderr (never on stdout, which scripts parse)."""
    print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def exit_code_of(exc: BaseException) -> int | None:
    """The exit code of an error a command reports in one line (None: not one of ours, let it show)."""
    if isinstance(exc, UsageError):
        return EXIT_USAGE
    if isinstance(exc, BenchError):
        return EXIT_DEVICE_ERROR
    from bench.client.ownership import BoardHeld

    if isinstance(exc, BoardHeld):
        return EXIT_DEVICE_ERROR
    if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError):
        return EXIT_DEVICE_ERROR  # the system failed: a full disk, a folder we may not write
    return None


async def _wait_for_keeping_cancellation(aw: Any, timeout: float | None) -> Any:
    """``asyncio.wait_for`` as Python 3.12 has it. Python 3.11's returns the result, and drops the
    cancellation, when the awaited future completes in the same loop iteration as the task is cancelled: in
    lockstep a board's reply often does, so a Ctrl-C could be lost and the command run on."""
    import asyncio

    if timeout is None:
        return await aw
    if timeout <= 0:
        future = asyncio.ensure_future(aw)
        if future.done():
            return future.result()
        future.cancel()
        await asyncio.wait([future])  # returns once it ended, without raising what it raised
        try:
            return future.result()
        except asyncio.CancelledError as exc:
            raise TimeoutError from exc
    async with asyncio.timeout(timeout):
        return await aw


@contextlib.contextmanager
def keeping_cancellations() -> Iterator[None]:
    """While the block runs, ``asyncio.wait_for`` is the one that never drops a cancellation (before Python
    3.12; the library's code calls it as ``asyncio.wait_for``)."""
    import asyncio

    original = asyncio.wait_for
    if sys.version_info < (3, 12):
        asyncio.wait_for = _wait_for_keeping_cancellation  # type: ignore[assignment]
    try:
        yield
    finally:
        asyncio.wait_for = original


def run(coro: Coroutine[Any, Any, int]) -> int:
    """Run a command's coroutine and return its exit code; the bench's errors become one line on stderr and
    their code (:func:`exit_code_of`).

    SIGINT (Ctrl-C, ``kill -INT``) cancels the coroutine, its ``finally`` blocks put the boards idle and
    stop the built-in emulator, and the exit code is 130 whatever the coroutine then returns. A coroutine
    still running is cancelled again every RECANCEL_S; the third SIGINT exits at once. A command that runs
    until stopped maps 130 to 0 itself."""
    import asyncio

    interrupts = 0

    async def main() -> int:
        loop = asyncio.get_running_loop()
        task = asyncio.current_task()
        assert task is not None

        def keep_cancelling() -> None:
            if not task.done():
                task.cancel()
                loop.call_later(RECANCEL_S, keep_cancelling)

        def on_interrupt() -> None:
            nonlocal interrupts
            interrupts += 1
            if interrupts >= FORCED_EXIT_INTERRUPTS:
                os._exit(EXIT_INTERRUPTED)
            if interrupts == 1:
                keep_cancelling()

        loop.add_signal_handler(signal.SIGINT, on_interrupt)
        try:
            return await coro
        finally:
            loop.remove_signal_handler(signal.SIGINT)

    try:
        with keeping_cancellations():
            code = asyncio.run(main())
    except (KeyboardInterrupt, asyncio.CancelledError):
        code = EXIT_INTERRUPTED
    except BaseException as exc:
        known = exit_code_of(exc)
        if known is None:
            raise
        if not interrupts:
            fail(str(exc))
        code = known
    return EXIT_INTERRUPTED if interrupts else code


def strict_json(obj: Any) -> Any:
    """``obj`` as strict JSON can hold it: NaN and infinities become null, tuples lists, numpy scalars
    Python numbers, paths strings."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, bool | int | str) or obj is None:
        return obj
    if isinstance(obj, Mapping):
        return {str(k): strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    item = getattr(obj, "item", None)
    if callable(item):
        return strict_json(item())
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return strict_json(tolist())
    return str(obj)


def json_text(obj: Any, *, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` (:func:`strict_json`; never NaN)."""
    return json.dumps(strict_json(obj), sort_keys=True, allow_nan=False, indent=indent)


def print_json(obj: Any) -> None:
    """One strict JSON object on stdout (the form scripts parse)."""
    print(json_text(obj), flush=True)


def pace_lockstep(client: BoardClient, refresh_s: float) -> asyncio.Task[None]:
    """A task granting ticks at the wall-clock rate, so that a lockstep device runs in real time while a
    command watches it (cancel it to stop)."""
    import asyncio

    async def pace() -> None:
        started = time.monotonic()
        granted = 0
        while True:
            due = int((time.monotonic() - started) / client.tick_s) + 1
            if due > granted:
                await client.grant_ticks(due - granted)
                granted = due
            await asyncio.sleep(refresh_s)

    return asyncio.get_running_loop().create_task(pace(), name="lockstep pacer")


async def stop_task(task: asyncio.Task[None] | None) -> None:
    """Cancel ``task`` and wait for it (nothing for None)."""
    import asyncio

    if task is None:
        return
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError, Exception):
        await task


__all__ = [
    "EXIT_DEVICE_ERROR",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "add_board_argument",
    "add_port_arguments",
    "add_register_argument",
    "address",
    "connected",
    "exit_code_of",
    "fail",
    "json_text",
    "note",
    "pace_lockstep",
    "print_json",
    "run",
    "session_options",
    "strict_json",
]
