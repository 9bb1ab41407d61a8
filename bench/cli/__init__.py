"""Command line of the host bench (``pneumo-bench``): the dispatcher and its subcommands.

Each command lives in its own module ``bench/cli/<name>_cmd.py`` exposing ``register(subparsers)``, which
adds a parser and sets ``func`` to a handler ``(args) -> exit code``. The core commands (info, monitor,
get, set, export, ports) come first; every other ``*_cmd`` module in this package (campaign, identify, design,
...) is found and registered after them, in name order.

Start-up is kept short: a module that states its ``NAME`` and one-line ``HELP`` is only listed (by those)
unless its command is the one being run, so ``pneumo-bench --help`` builds no command's parser; and the
command modules import their libraries when they run, not when they are imported. Exit codes: see
:mod:`bench.cli.common`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
from collections.abc import Collection, Sequence
from types import ModuleType

from bench.cli import export_cmd, get_cmd, info_cmd, monitor_cmd, ports_cmd, set_cmd
from bench.cli.common import EXIT_INTERRUPTED, EXIT_USAGE, PROG
from protocol.meta import package_version

CORE_COMMANDS: tuple[ModuleType, ...] = (info_cmd, monitor_cmd, get_cmd, set_cmd, export_cmd, ports_cmd)
COMMAND_SUFFIX = "_cmd"


def command_modules() -> list[ModuleType]:
    """The core command modules, then every other ``*_cmd`` module of this package by name."""
    core = {module.__name__ for module in CORE_COMMANDS}
    names = sorted(
        f"{__name__}.{info.name}"
        for info in pkgutil.iter_modules(__path__)
        if info.name.endswith(COMMAND_SUFFIX) and f"{__name__}.{info.name}" not in core
    )
    return [*CORE_COMMANDS, *(importlib.import_module(name) for name in names)]


def _listed_only(module: ModuleType, full: Collection[str] | None) -> bool:
    """True when ``module``'s command is only listed: it states NAME and HELP and is not in ``full``."""
    name = getattr(module, "NAME", None)
    return full is not None and isinstance(name, str) and hasattr(module, "HELP") and name not in full


class _VersionAction(argparse.Action):
    """``--version``: the distribution's version, looked up only when asked (it costs tens of ms)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **_: object) -> None:
        super().__init__(
            option_strings, dest, nargs=0, default=argparse.SUPPRESS, help="show the version and exit"
        )

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        print(f"{parser.prog} {package_version()}")
        parser.exit()


def build_parser(full: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The command line's parser; ``full`` names the commands whose own parsers are built (None: all)."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Drive a pneumatic actuator board (real or emulated): campaigns, logging, reports. "
        "Without --port, commands start the built-in emulator. Exit codes: 0 ok, 1 device or link error, "
        "2 usage error or bad input, 130 interrupted (Ctrl-C).",
    )
    parser.add_argument("--version", action=_VersionAction)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in command_modules():
        if _listed_only(module, full):
            subparsers.add_parser(module.NAME, help=module.HELP, add_help=False)
        else:
            module.register(subparsers)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The command word of ``argv`` (the first argument that is not an option)."""
    return next((arg for arg in argv if not arg.startswith("-")), None)


def _die_of_sigpipe() -> None:
    """The reader of our output went away (``| head``): end quietly, as a Unix tool killed by SIGPIPE."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush must not fail again
    except (OSError, ValueError):
        pass
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGPIPE)


def main(argv: Sequence[str] | None = None) -> int:
    arguments = list(sys.argv[1:] if argv is None else argv)
    try:
        command = _command_of(arguments)
        parser = build_parser(() if command is None else (command,))
        args = parser.parse_args(arguments)
        if getattr(args, "func", None) is None:
            parser.print_help()
            return EXIT_USAGE
        code = int(args.func(args))
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        _die_of_sigpipe()
        return 128 + getattr(signal, "SIGPIPE", 13)
    except KeyboardInterrupt:  # Ctrl-C before a command's event loop runs (while it loads its libraries)
        return EXIT_INTERRUPTED


__all__ = ["build_parser", "main"]
