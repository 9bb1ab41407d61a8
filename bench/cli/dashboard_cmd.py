"""``pneumo-bench dashboard``: a live web page of several boards, and a viewer of recorded runs.

    pneumo-bench dashboard [--port URL | --mqtt URL] [--http 127.0.0.1:8050] [--enable-commands 0x10,...]
                           [--stream-boards 0x10,...] [--db RUN.db] [--buffer-s S] [--runs PATH]

Without ``--mqtt`` it streams the boards itself (the built-in emulator, real time, when no ``--port`` is
given) and records them to a run database; with ``--mqtt`` it shows every board published under
``pneumo/v1/+/+/...``. It prints the page's URL, which carries the session token, and serves until Ctrl-C
(exit 0). Commands are refused unless the board is named in ``--enable-commands``. See docs/dashboard.md.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.cli.common import EXIT_DEVICE_ERROR, EXIT_OK, EXIT_USAGE, add_port_arguments, fail, run

if TYPE_CHECKING:
    import asyncio

    from bench.client import BoardClient
    from bench.dashboard.app import DashboardApp
    from bench.dashboard.commands import DashboardCommands
    from bench.dashboard.embedded import EmbeddedSource
    from bench.dashboard.hub import DashboardHub
    from bench.dashboard.link import Connector
    from bench.dashboard.security import HttpAddress

NAME = "dashboard"
HELP = "serve a live web dashboard of the boards, and a viewer of recorded runs"

DASHBOARD_DEFAULT_SPEED = "1"
"""The built-in emulator runs in real time under the dashboard, like hardware."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Serve a web page that plots every board live (position, force, setpoints, PWM, mode, "
        "faults, link health) and opens recorded runs. Without --port or --mqtt the built-in emulator is "
        "started. The URL printed carries the session token. Ctrl-C stops (exit 0).",
    )
    add_port_arguments(parser, default_speed=DASHBOARD_DEFAULT_SPEED)
    parser.add_argument(
        "--mqtt", metavar="URL", help="show every bench on this broker instead of streaming boards here"
    )
    parser.add_argument(
        "--http",
        default=None,
        metavar="HOST:PORT",
        help="where the page is served (default 127.0.0.1:8050; port 0 = any free port)",
    )
    parser.add_argument(
        "--enable-commands",
        default="",
        metavar="ADDR,...",
        help="boards the page may command (mode, setpoint, ks, stop); default none",
    )
    parser.add_argument(
        "--stream-boards",
        metavar="ADDR,...",
        help="boards to stream (default: the emulator's boards, or every board that answers on --port)",
    )
    parser.add_argument(
        "--period", type=int, default=1, help="telemetry period in ticks (default %(default)s)"
    )
    parser.add_argument(
        "--db", type=Path, help="record the session to this new run database (default: a temporary one)"
    )
    parser.add_argument(
        "--buffer-s", type=float, default=None, help="seconds kept in memory per board (default 120)"
    )
    parser.add_argument("--runs", metavar="PATH", help="results folder or run database to open in the viewer")
    parser.add_argument(
        "--token-file",
        type=Path,
        metavar="FILE",
        help="where the session token is kept and reused at every start, mode 0600 "
        "(default ~/.config/pneumo-hil/dashboard.token; PNEUMO_DASHBOARD_TOKEN wins over it)",
    )
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from bench.dashboard.hub import DEFAULT_BUFFER_S
    from bench.dashboard.security import DEFAULT_HTTP, AddressError, parse_http_address
    from bench.dashboard.server import session_token
    from bench.mqtt.bridge import parse_board_list
    from bench.mqtt.settings import MqttUrlError, parse_mqtt_url

    try:
        address = parse_http_address(args.http or DEFAULT_HTTP)
        token = session_token(args.token_file)
        enabled = parse_board_list(args.enable_commands)
        stream_boards = parse_board_list(args.stream_boards) if args.stream_boards else None
        settings = parse_mqtt_url(args.mqtt) if args.mqtt else None
    except (AddressError, MqttUrlError, ValueError) as exc:
        fail(str(exc))
        return EXIT_USAGE
    if settings is not None:
        given = [
            name
            for name, value in (
                ("--port", args.port),
                ("--stream-boards", args.stream_boards),
                ("--db", args.db),
            )
            if value
        ]
        if given:
            fail(f"--mqtt shows the boards other benches publish; it does not take {', '.join(given)}")
            return EXIT_USAGE
        if enabled:
            fail(
                "--enable-commands applies to boards this dashboard streams itself; a bench on MQTT takes "
                "commands on its own topics (pneumo-bench bridge --enable-commands, docs/mqtt.md)"
            )
            return EXIT_USAGE
    buffer_s = DEFAULT_BUFFER_S if args.buffer_s is None else args.buffer_s
    if not buffer_s > 0:
        fail(f"--buffer-s must be positive, got {args.buffer_s}")
        return EXIT_USAGE
    if not 1 <= args.period <= 0xFFFF:
        fail(f"--period must be 1..65535 ticks, got {args.period}")
        return EXIT_USAGE
    if args.db is not None and args.db.exists():
        fail(f"run database {args.db} already exists; choose a new file")
        return EXIT_USAGE
    if args.runs is not None and not Path(args.runs).exists():
        fail(f"--runs {args.runs}: no such file or folder")
        return EXIT_USAGE
    if settings is not None:
        return run(_mqtt(args, address, token, settings, buffer_s))
    return run(_embedded(args, address, token, enabled, stream_boards, buffer_s))


async def _listen(stack: contextlib.AsyncExitStack, app: Any, address: object) -> Any:
    """The server listening at ``address`` for the rest of ``stack``, or None (said on stderr) when the
    address cannot be used."""
    from bench.dashboard.security import AddressError
    from bench.dashboard.server import serve

    try:
        return await stack.enter_async_context(serve(app, address))
    except AddressError as exc:
        fail(str(exc))
        return None


@contextlib.contextmanager
def _stop_on_signals(stop: asyncio.Event):  # type: ignore[no-untyped-def]
    import asyncio

    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        yield
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(Exception):
                loop.remove_signal_handler(sig)


def _announce(url: str, warning: str | None, what: str) -> None:
    if warning:
        print(warning, file=sys.stderr, flush=True)
    print(f"dashboard: {what}; Ctrl-C to stop", file=sys.stderr, flush=True)
    print(url, flush=True)


async def _embedded(
    args: argparse.Namespace,
    address: object,
    token: str,
    enabled: frozenset[int],
    stream_boards: frozenset[int] | None,
    buffer_s: float,
) -> int:
    from bench.client import BoardClient
    from bench.dashboard.app import DashboardApp
    from bench.dashboard.embedded import EmbeddedSource
    from bench.dashboard.hub import DashboardHub
    from bench.dashboard.security import Guard, HttpAddress

    assert isinstance(address, HttpAddress)
    connector = _connector(args)
    client = BoardClient()
    source: EmbeddedSource | None = None
    try:
        await connector.open(client)  # the first connection must work: a wrong port is an error at once
        boards = await _boards_to_stream(connector, client, stream_boards)
        if not boards:
            fail(
                f"no actuator board answers on {connector.label} (pneumo-bench info --port ... scans the bus)"
            )
            return EXIT_DEVICE_ERROR
        hub = DashboardHub(buffer_s=buffer_s, tick_s=client.tick_s, title="pneumo-bench dashboard")
        commands = None
        if enabled:
            commands = _commands(client, enabled, boards, hub)
            if commands is None:
                return EXIT_USAGE
        app = DashboardApp(hub, Guard(token, address), commands=commands, runs_path=args.runs)
        source = EmbeddedSource(
            client,
            hub,
            boards,
            connector=connector,
            period_ticks=args.period,
            db_path=args.db,
            port_label=connector.label,
        )
        return await _serve_until_stopped(
            app, address, source, client, connector.label, commands, boards, enabled
        )
    finally:
        await client.close()
        await connector.close()
        if source is not None:
            source.cleanup()


def _connector(args: argparse.Namespace) -> Connector:
    """The link to the boards: the port given, or the built-in emulator (real time) without one."""
    from bench.dashboard.link import BuiltinConnector, PortConnector
    from bench.workflows.session import EmulatorOptions

    if args.port is not None:
        return PortConnector(args.port, args.baud)
    options = EmulatorOptions(args.plant, args.boards, args.seed, args.speed, args.plant_params)
    return BuiltinConnector(options, args.baud)


async def _boards_to_stream(
    connector: Connector, client: BoardClient, stream_boards: frozenset[int] | None
) -> tuple[int, ...]:
    """The boards shown: those named by --stream-boards, else the built-in emulator's, else those that
    answer a scan of the bus (empty when none does)."""
    from bench.dashboard.link import BuiltinConnector, scan_boards

    if stream_boards:
        return tuple(sorted(stream_boards))
    if isinstance(connector, BuiltinConnector) and connector.handle is not None:
        return tuple(connector.handle.boards)
    return tuple(await scan_boards(client))


def _commands(
    client: BoardClient, enabled: frozenset[int], boards: tuple[int, ...], hub: DashboardHub
) -> DashboardCommands | None:
    """The page's commands for the boards named in --enable-commands, each board's facts shown on its
    tile; None (the reason printed) when the names do not fit the boards."""
    from bench.dashboard.commands import DashboardCommands
    from bench.mqtt.topics import format_board

    try:
        return DashboardCommands(
            client, enabled, boards, on_state=lambda b, facts: hub.set_extra(format_board(b), facts)
        )
    except ValueError as exc:
        fail(str(exc))
        return None


async def _serve_until_stopped(
    app: DashboardApp,
    address: HttpAddress,
    source: EmbeddedSource,
    client: BoardClient,
    port_label: str,
    commands: DashboardCommands | None,
    boards: tuple[int, ...],
    enabled: frozenset[int],
) -> int:
    """Serve the page and stream the boards into it until Ctrl-C (or the source ends); the URL printed
    once the server listens. A failure of the source that is not the link's propagates (exit 1)."""
    import asyncio

    from bench.mqtt.topics import format_board

    stop = asyncio.Event()
    with _stop_on_signals(stop):
        async with contextlib.AsyncExitStack() as stack:
            running = await _listen(stack, app, address)
            if running is None:
                return EXIT_USAGE
            task = asyncio.create_task(source.run(stop), name="dashboard source")
            names = ", ".join(format_board(b) for b in boards)
            allowed = ", ".join(format_board(b) for b in sorted(enabled)) or "none"
            client.reach(  # how a program refused the port reaches the boards
                dashboard=running.url.split("?", 1)[0],
                dashboard_commands=[format_board(b) for b in sorted(enabled)],
            )
            _announce(
                running.url, running.warning, f"{names} on {port_label}; commands enabled for: {allowed}"
            )
            waiter = asyncio.create_task(stop.wait())
            await asyncio.wait({task, waiter}, return_when=asyncio.FIRST_COMPLETED)
            waiter.cancel()
            if commands is not None:
                await commands.close()
            stop.set()
            await task  # a failure that is not the link's propagates: exit 1
    return EXIT_OK


async def _mqtt(
    args: argparse.Namespace, address: object, token: str, settings: object, buffer_s: float
) -> int:
    import asyncio

    from bench.dashboard.app import DashboardApp
    from bench.dashboard.hub import DashboardHub
    from bench.dashboard.mqtt_source import MqttSource
    from bench.dashboard.security import Guard, HttpAddress
    from bench.mqtt.settings import MqttSettings

    assert isinstance(address, HttpAddress) and isinstance(settings, MqttSettings)
    hub = DashboardHub(buffer_s=buffer_s, title="pneumo-bench dashboard (MQTT)")
    app = DashboardApp(hub, Guard(token, address), runs_path=args.runs)
    source = MqttSource(settings, hub)
    stop = asyncio.Event()
    with _stop_on_signals(stop):
        async with contextlib.AsyncExitStack() as stack:
            running = await _listen(stack, app, address)
            if running is None:
                return EXIT_USAGE
            _announce(running.url, running.warning, f"every bench on {settings.redacted_url()}")
            await source.run(stop)
    return EXIT_OK
