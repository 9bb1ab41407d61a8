"""What every command shares: port options and their session (:mod:`bench.workflows.session`), exit codes."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import sys
from collections.abc import AsyncIterator, Coroutine
from pathlib import Path
from typing import Any

from bench.client import BoardClient
from bench.errors import BenchError, UsageError
from bench.launcher import DEFAULT_PLANT, DEFAULT_SEED, PLANTS, EmulatorHandle
from bench.workflows.session import EmulatorOptions, SessionOptions, open_session
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS, DEFAULT_BAUD
from protocol.meta import EXIT_DEVICE_ERROR, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

PROG = "pneumo-bench"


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
    if value <= 0:
        raise argparse.ArgumentTypeError(f"speed must be positive, got {text}")
    return value


def plant_params_file(text: str) -> str:
    """A ``--plant-params`` path that exists (the emulator checks its content, naming the parameter)."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no such plant parameter file: {text!r}")
    return str(path.resolve())


def add_port_arguments(parser: argparse.ArgumentParser, *, default_speed: str = "1") -> None:
    """--port/--baud, and how to start the built-in emulator when no --port is given."""
    group = parser.add_argument_group("board connection")
    group.add_argument(
        "--port",
        metavar="URL",
        help="pyserial URL of the board: /dev/ttyUSB0, /dev/pts/N, socket://host:port, loop:// "
        "(default: start the built-in emulator on a pty)",
    )
    group.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="baud rate (default %(default)s)")
    emu = parser.add_argument_group("built-in emulator (only without --port)")
    emu.add_argument(
        "--plant", choices=PLANTS, default=DEFAULT_PLANT, help="plant model (default %(default)s)"
    )
    emu.add_argument(
        "--plant-params",
        metavar="FILE",
        type=plant_params_file,
        help="plant parameter file (TOML or JSON, docs/plant.md) describing your own cylinder",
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
async def connected(args: argparse.Namespace) -> AsyncIterator[tuple[BoardClient, EmulatorHandle | None]]:
    """A client on ``--port``, or on a freshly started built-in emulator (stopped afterwards)."""
    async with open_session(session_options(args)) as session:
        yield session.client, session.emulator


def fail(message: str) -> None:
    """One line on stderr, prefixed with the program name."""
    print(f"{PROG}: error: {message}", file=sys.stderr)


def run(coro: Coroutine[Any, Any, int]) -> int:
    """Run a command's coroutine; map the bench's errors to exit codes (1 device/link, 2 usage)."""
    try:
        return asyncio.run(coro)
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    except BenchError as exc:
        fail(str(exc))
        return EXIT_DEVICE_ERROR
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


def print_json(obj: Any) -> None:
    """One JSON object on stdout (the form scripts parse)."""
    print(json.dumps(obj, sort_keys=True), flush=True)


__all__ = [
    "EXIT_DEVICE_ERROR",
    "EXIT_OK",
    "EXIT_USAGE",
    "add_board_argument",
    "add_port_arguments",
    "address",
    "connected",
    "fail",
    "print_json",
    "run",
    "session_options",
]
