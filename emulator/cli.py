"""Command line of the emulator (``pneumo-emulator``, ``python -m emulator``).

Starts the emulated bridge and its actuator boards behind a pty and/or a TCP port, prints where they
are as soon as they are open (one JSON line with ``--json``), logs to stderr, and shuts down cleanly on
SIGINT or SIGTERM (valves closed first, then the links, then the symlink). Exit status: 0 after a clean
shutdown, 2 for a bad argument or configuration (the message names it), 1 when an endpoint cannot be
opened (e.g. the TCP port is in use) or the emulator fails.

While it runs, the emulator announces itself in a file of the runtime folder (:func:`runtime_dir`): its
``--json`` line, so that ``pneumo-bench ports`` can say where a running emulator listens. The file goes
when the emulator ends; one left by an emulator that was killed is ignored (its process is gone).
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import json
import os
import sys
import tempfile
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from emulator.plant import save_params
from protocol.meta import EXIT_DEVICE_ERROR, EXIT_OK, EXIT_USAGE, package_version

EXIT_RUNTIME_ERROR = EXIT_DEVICE_ERROR

RUNTIME_DIR_ENV = "PNEUMO_HIL_RUNTIME_DIR"
"""Environment variable naming the folder where running emulators announce themselves."""

ANNOUNCE_PREFIX = "emulator-"
"""Announcement files are ``emulator-<pid>.json``."""

OPEN_HOST_WARNING = (
    "pneumo-emulator: warning: TCP on {host} accepts connections from other machines, and the board "
    "protocol has no authentication: anyone who can reach port {port} can drive the boards (valves, "
    "setpoints, the watchdog). Keep the default 127.0.0.1 and reach it through an SSH tunnel, or firewall "
    "the port."
)
"""Printed when the TCP endpoint binds to an address other machines can reach."""

FLAG_KEYS = {
    "boards": "boards",
    "addresses": "addresses",
    "plant": "plant",
    "plant_params": "plant_params",
    "seed": "seed",
    "speed": "speed",
    "realtime_priority": "realtime_priority",
    "firmware": "firmware",
    "plant_impl": "plant_impl",
    "nv_store": "nv_store",
    "pty": "endpoints.pty",
    "link": "endpoints.link",
    "tcp": "endpoints.tcp",
    "host": "endpoints.host",
    "baud": "endpoints.baud",
    "latency_ms": "endpoints.latency_ms",
    "listen": "endpoints.listen",
    "tick_stamps": "tick_stamps",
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
    _what_runs(parser)
    parser.add_argument("--pty", action="store_true", help="open a pty (the default when no --tcp is given)")
    parser.add_argument("--link", metavar="PATH", help="publish the pty as this stable symlink")
    parser.add_argument("--tcp", metavar="PORT", help="listen on this TCP port (0 = any free port)")
    parser.add_argument("--host", metavar="HOST", help="TCP bind address (default 127.0.0.1)")
    parser.add_argument(
        "--listen",
        action="append",
        metavar="URL",
        help="one more endpoint, by URL (repeatable): rfc2217://127.0.0.1:PORT (RFC 2217: serial over TCP "
        "with baud, DTR/RTS and break), tcp://HOST:PORT, pty:// or pty:///LINK; port 0 = any free port",
    )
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
    parser.add_argument(
        "--tick-stamps",
        dest="tick_stamps",
        metavar="FILE",
        help="benchmarks: append each tick's wall time to FILE (u32 tick, f64 Unix s, little-endian; "
        "emulator/devicetime/stamps.py); off by default, nothing changes on the wire",
    )
    parser.add_argument("--config", metavar="FILE", help="TOML configuration (flags override it)")
    parser.add_argument("--json", action="store_true", help="print the endpoints as one JSON line")
    parser.add_argument(
        "--write-plant-template",
        dest="write_plant_template",
        metavar="FILE",
        help="write the default parameters of --plant (nonlinear unless given) to FILE (.toml or .json), "
        "a template for your own cylinder's --plant-params, and exit",
    )
    parser.add_argument(
        "--log-level",
        dest="log_level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="stderr log level (default INFO)",
    )
    return parser


def _what_runs(parser: argparse.ArgumentParser) -> None:
    """The options that choose what runs behind the endpoints: the plant and its implementation, the
    firmware, the boards' stores."""
    parser.add_argument("--plant", metavar="{nonlinear,linear}", help="plant model (default nonlinear)")
    parser.add_argument("--plant-params", dest="plant_params", metavar="FILE", help="plant parameter file")
    parser.add_argument(
        "--firmware",
        metavar="{python,c,avr}",
        help="firmware: python (default), c (the C99 firmware built for this machine), or avr (the C bridge "
        "and the boards' flashable ATmega328P image in simavr)",
    )
    parser.add_argument(
        "--plant-impl",
        dest="plant_impl",
        metavar="{python,c}",
        help="what integrates the physical plant: python (default, the reference) or c (the same equations "
        "compiled for this machine, 10-20x faster per plant step)",
    )
    parser.add_argument(
        "--nv-store",
        dest="nv_store",
        metavar="FILE",
        help="keep the boards' non-volatile stores in FILE (read at start, written at every save; default: "
        "in memory, each board commissioned for its plant)",
    )


def command_line_settings(args: argparse.Namespace) -> dict[str, tuple[Any, str]]:
    """The flags given, as labelled configuration settings (label = the flag)."""
    settings: dict[str, tuple[Any, str]] = {}
    for dest, key in FLAG_KEYS.items():
        if hasattr(args, dest):
            flag = "--no-realtime-priority" if dest == "realtime_priority" else "--" + dest.replace("_", "-")
            settings[key] = (getattr(args, dest), flag)
    return settings


def runtime_dir() -> Path:
    """Where running emulators announce themselves: $PNEUMO_HIL_RUNTIME_DIR, else a ``pneumo-hil`` folder in
    $XDG_RUNTIME_DIR, else one per user in the temporary folder."""
    given = os.environ.get(RUNTIME_DIR_ENV)
    if given:
        return Path(given)
    xdg = os.environ.get("XDG_RUNTIME_DIR")
    if xdg:
        return Path(xdg) / "pneumo-hil"
    return Path(tempfile.gettempdir()) / f"pneumo-hil-{os.getuid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def running_emulators() -> list[dict[str, Any]]:
    """The ``--json`` lines of the emulators running now (their announcements whose process lives)."""
    found: list[dict[str, Any]] = []
    folder = runtime_dir()
    if not folder.is_dir():
        return found
    for path in sorted(folder.glob(f"{ANNOUNCE_PREFIX}*.json")):
        try:
            info = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(info, dict) and isinstance(info.get("pid"), int) and _alive(info["pid"]):
            found.append(info)
    return found


@contextlib.contextmanager
def announced(info: dict[str, Any]) -> Iterator[None]:
    """Announce a running emulator (see the module doc) for as long as the block runs; best effort."""
    path = runtime_dir() / f"{ANNOUNCE_PREFIX}{os.getpid()}.json"
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        path.write_text(json.dumps(info) + "\n")
    except OSError:
        path = None  # type: ignore[assignment]
    try:
        yield
    finally:
        if path is not None:
            with contextlib.suppress(OSError):
                path.unlink()


def reachable_from_outside(host: str) -> bool:
    """True unless ``host`` is a loopback address or ``localhost``."""
    if host.strip().lower() == "localhost":
        return False
    try:
        return not ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return True  # a host name: it may well resolve to a public interface


def listening_hosts(config: Any) -> list[tuple[str, int | None]]:
    """(host, port) of every endpoint that listens on a network address."""

    found = []
    for url in config.endpoint_urls:
        parts = urllib.parse.urlsplit(url)
        if parts.hostname and parts.port is not None:
            found.append((parts.hostname, parts.port))
    return found


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if hasattr(args, "write_plant_template"):
        return _write_template(args)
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
    if config.plant_params is not None:
        _log_derived_limits(config.plant_params)
    for host, port in listening_hosts(config):
        if reachable_from_outside(host):
            print(OPEN_HOST_WARNING.format(host=host, port=port or "(any)"), file=sys.stderr)
    with contextlib.ExitStack() as stack:

        def on_ready(info: EndpointInfo) -> None:
            stack.enter_context(announced(info.as_json()))
            print(json.dumps(info.as_json()) if as_json else info.describe(), flush=True)

        from emulator.cfirmware.build import BuildFailed, CompilerMissing

        try:
            return run_blocking(config, on_ready)
        except (CompilerMissing, BuildFailed) as error:  # --firmware c, --plant-impl c: a build failed
            print(f"pneumo-emulator: error: {error}", file=sys.stderr)
            return EXIT_RUNTIME_ERROR
        except EndpointError as error:
            print(f"pneumo-emulator: error: {error}", file=sys.stderr)
            return EXIT_RUNTIME_ERROR


def _log_derived_limits(plant_params: Any) -> None:
    """Say which board limits the parameter file sets (they differ from the protocol table's defaults)."""
    import logging

    from emulator.assembly import plant_register_defaults
    from protocol.registers import by_name

    shown = []
    for name, raw in plant_register_defaults(plant_params).items():
        reg = by_name(name)
        shown.append(f"{name} {raw * reg.scale:g} {reg.unit}" + (" (off)" if raw == 0 else ""))
    if shown:
        logging.getLogger(__name__).info("limits from the plant parameters: %s", ", ".join(shown))


def _write_template(args: argparse.Namespace) -> int:
    from emulator.config import ConfigError, default_plant_params

    target = Path(args.write_plant_template)
    try:
        params = default_plant_params(getattr(args, "plant", "nonlinear"))
        if target.exists():
            raise ConfigError("--write-plant-template", f"{target} exists already; choose a new file")
        save_params(target, params)
    except ConfigError as error:
        print(f"pneumo-emulator: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, OSError) as error:
        print(f"pneumo-emulator: error: --write-plant-template: {error}", file=sys.stderr)
        return EXIT_USAGE
    print(target)
    return EXIT_OK
