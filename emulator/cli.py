"""Command line of the emulator (``pneumo-emulator``, ``python -m emulator``).

Starts the emulated bridge and its actuator boards behind a pty and/or a TCP port, prints where they
are as soon as they are open (one JSON line with ``--json``), logs to stderr, and shuts down cleanly on
SIGINT or SIGTERM (valves closed first, then the links, then the symlink). Exit status: 0 after a clean
shutdown, 2 for a bad argument or configuration (the message names it), 1 when an endpoint cannot be
opened (e.g. the TCP port is in use) or the emulator fails.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from protocol.meta import package_version

EXIT_OK = 0
EXIT_RUNTIME_ERROR = 1
EXIT_USAGE = 2

FLAG_KEYS = {
    "boards": "boards",
    "addresses": "addresses",
    "plant": "plant",
    "plant_params": "plant_params",
    "seed": "seed",
    "speed": "speed",
    "realtime_priority": "realtime_priority",
    "firmware": "firmware",
    "pty": "endpoints.pty",
    "link": "endpoints.link",
    "tcp": "endpoints.tcp",
    "host": "endpoints.host",
    "baud": "endpoints.baud",
    "latency_ms": "endpoints.latency_ms",
}
"""argparse destination -> configuration key (see emulator/config.py)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pneumo-emulator",
        description="Emulate the PSoC bridge board and its actuator boards behind a pty or TCP port.",
        epilog="Point any serial tool at the printed pty path (or --link), or pyserial at the socket:// URL.",
        argument_default=argparse.SUPPRESS,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    parser.add_argument("--boards", metavar="N", help="actuator boards on the bus, 1..16 (default 1)")
    parser.add_argument(
        "--addresses", metavar="A,B,...", help="their I2C addresses, e.g. 0x10,0x11 (default from 0x10)"
    )
    parser.add_argument("--plant", metavar="{nonlinear,linear}", help="plant model (default nonlinear)")
    parser.add_argument("--plant-params", dest="plant_params", metavar="FILE", help="plant parameter file")
    parser.add_argument(
        "--firmware", metavar="{python,c}", help="bridge and board firmware: python (default) or c (C99)"
    )
    parser.add_argument("--pty", action="store_true", help="open a pty (the default when no --tcp is given)")
    parser.add_argument("--link", metavar="PATH", help="publish the pty as this stable symlink")
    parser.add_argument("--tcp", metavar="PORT", help="listen on this TCP port (0 = any free port)")
    parser.add_argument("--host", metavar="HOST", help="TCP bind address (default 127.0.0.1)")
    parser.add_argument(
        "--speed", metavar="X|max", help="device time: 1 real time (default), X accelerated, max lockstep"
    )
    parser.add_argument(
        "--no-realtime-priority",
        dest="realtime_priority",
        action="store_false",
        help="do not run the tick thread SCHED_FIFO in real time (it is by default, when permitted)",
    )
    parser.add_argument("--baud", metavar="B", help="pace bytes at B baud, 8N1 (default: unpaced)")
    parser.add_argument(
        "--latency-ms", dest="latency_ms", metavar="L", help="added one-way link latency in ms (default 0)"
    )
    parser.add_argument("--seed", metavar="S", help="seed of sensor noise and link faults (default 0)")
    parser.add_argument("--config", metavar="FILE", help="TOML configuration (flags override it)")
    parser.add_argument("--json", action="store_true", help="print the endpoints as one JSON line")
    parser.add_argument(
        "--log-level",
        dest="log_level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="stderr log level (default INFO)",
    )
    return parser


def command_line_settings(args: argparse.Namespace) -> dict[str, tuple[Any, str]]:
    """The flags given, as labelled configuration settings (label = the flag)."""
    settings: dict[str, tuple[Any, str]] = {}
    for dest, key in FLAG_KEYS.items():
        if hasattr(args, dest):
            flag = "--no-realtime-priority" if dest == "realtime_priority" else "--" + dest.replace("_", "-")
            settings[key] = (getattr(args, dest), flag)
    return settings


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from emulator.logs import configure_logging

    flush_logs = configure_logging(args.log_level)
    try:
        return _run(args)
    finally:
        flush_logs()


def _run(args: argparse.Namespace) -> int:
    from emulator.config import ConfigError, load_config_file, resolve_config

    try:
        settings = load_config_file(args.config) if hasattr(args, "config") else {}
        settings.update(command_line_settings(args))
        config = resolve_config(settings)
    except ConfigError as error:
        print(f"pneumo-emulator: error: {error}", file=sys.stderr)
        return EXIT_USAGE

    from emulator.app import EndpointInfo, run_blocking
    from emulator.endpoints import EndpointError

    as_json = getattr(args, "json", False)

    def on_ready(info: EndpointInfo) -> None:
        print(json.dumps(info.as_json()) if as_json else info.describe(), flush=True)

    from emulator.cfirmware.build import BuildFailed, CompilerMissing

    try:
        return run_blocking(config, on_ready)
    except (CompilerMissing, BuildFailed) as error:  # --firmware c: the C firmware could not be built
        print(f"pneumo-emulator: error: {error}", file=sys.stderr)
        return EXIT_RUNTIME_ERROR
    except EndpointError as error:
        print(f"pneumo-emulator: error: {error}", file=sys.stderr)
        return EXIT_RUNTIME_ERROR
