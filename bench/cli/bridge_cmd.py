"""``pneumo-bench bridge``: publish a bench's telemetry on MQTT and serve guarded commands.

    pneumo-bench bridge --mqtt mqtt://127.0.0.1:1883 [--port URL] [--bench-id ID]
                        [--enable-commands 0x10,...] [--stream-boards 0x10,...] [--db RUN.db]
                        [--duration S] [--json]

Without ``--port`` it starts the built-in emulator (real time by default) and streams its boards. It runs
until Ctrl-C / SIGTERM (exit 0) or for ``--duration`` seconds of device time. Commands are refused unless
the board is named in ``--enable-commands``. Topics and payloads: docs/mqtt.md.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from bench.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    add_port_arguments,
    connected,
    fail,
    print_json,
    run,
)
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS

if TYPE_CHECKING:
    from bench.mqtt.bridge import BridgeOptions, BridgeReport
    from bench.mqtt.settings import MqttSettings

NAME = "bridge"
HELP = "publish telemetry on MQTT and serve guarded commands"

BRIDGE_DEFAULT_SPEED = "1"
"""The built-in emulator runs in real time under the bridge, like hardware."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from bench.mqtt.commands import DEFAULT_LEASE_MS, MAX_LEASE_MS
    from bench.mqtt.topics import DEFAULT_BENCH_ID

    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Stream the boards' telemetry to an MQTT broker (pneumo/v1/<bench-id>/...) and, for the "
        "boards named in --enable-commands, accept setpoint/ks/mode/stop commands. Without --port, the "
        "built-in emulator is started. Ctrl-C stops (exit 0).",
    )
    add_port_arguments(parser, default_speed=BRIDGE_DEFAULT_SPEED)
    parser.add_argument(
        "--mqtt",
        required=True,
        metavar="URL",
        help="broker: mqtt://[user[:password]@]host[:port] or mqtts://... [?client_id=ID&ca=CA.pem]",
    )
    parser.add_argument(
        "--bench-id", default=DEFAULT_BENCH_ID, help="topic level of this bench (%(default)s)"
    )
    parser.add_argument(
        "--enable-commands",
        default="",
        metavar="ADDR,...",
        help="boards that accept MQTT commands (default: none; commands are refused)",
    )
    parser.add_argument(
        "--stream-boards",
        metavar="ADDR,...",
        help="boards to stream (default: the emulator's boards, or 0x10 with --port)",
    )
    parser.add_argument(
        "--period", type=int, default=1, help="telemetry period in ticks (default %(default)s)"
    )
    parser.add_argument(
        "--max-lease-ms",
        type=int,
        default=MAX_LEASE_MS,
        help="longest lease a command may ask for; a commanded board goes idle when its lease lapses "
        "(default %(default)s ms; a command's lease_ms defaults to "
        f"{DEFAULT_LEASE_MS} ms)",
    )
    parser.add_argument("--db", type=Path, help="also log the telemetry to this run database (SQLite)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds of device time")
    parser.add_argument("--json", action="store_true", help="print the session report as one JSON object")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from bench.mqtt.bridge import parse_board_list
    from bench.mqtt.settings import MqttUrlError, parse_mqtt_url
    from bench.mqtt.topics import TopicError, validate_bench_id

    try:
        settings = parse_mqtt_url(args.mqtt)
        validate_bench_id(args.bench_id)
        enabled = parse_board_list(args.enable_commands)
        stream_boards = parse_board_list(args.stream_boards) if args.stream_boards else None
    except (MqttUrlError, TopicError, ValueError) as exc:
        fail(str(exc))
        return EXIT_USAGE
    if args.duration is not None and not args.duration > 0:
        fail(f"--duration must be positive, got {args.duration}")
        return EXIT_USAGE
    if not args.max_lease_ms >= 1:
        fail(f"--max-lease-ms must be at least 1, got {args.max_lease_ms}")
        return EXIT_USAGE
    if not 1 <= args.period <= 0xFFFF:
        fail(f"--period must be 1..65535 ticks, got {args.period}")
        return EXIT_USAGE
    if args.db is not None and args.db.exists():
        fail(f"run database {args.db} already exists; choose a new file")
        return EXIT_USAGE
    code = run(_bridge(args, settings, enabled, stream_boards))
    return EXIT_OK if code == EXIT_INTERRUPTED else code  # Ctrl-C is how the bridge is meant to end


async def _bridge(
    args: argparse.Namespace,
    settings: MqttSettings,
    enabled: frozenset[int],
    stream_boards: frozenset[int] | None,
) -> int:
    import asyncio

    from bench.mqtt.bridge import BridgeOptions, run_bridge
    from bench.mqtt.topics import format_board

    async with connected(args) as (client, handle):
        client.reach(  # a program refused this port is told how to reach the boards
            mqtt=settings.redacted_url(),
            bench_id=args.bench_id,
            commands=[format_board(b) for b in sorted(enabled)],
        )
        default = handle.boards if handle is not None and handle.boards else [DEFAULT_ACTUATOR_ADDRESS]
        boards = tuple(sorted(stream_boards)) if stream_boards else tuple(default)
        until_tick = None
        if args.duration is not None:
            until_tick = await client.device_tick() + round(args.duration / client.tick_s)
        try:
            options = BridgeOptions(
                boards=boards,
                bench_id=args.bench_id,
                enable_commands=enabled,
                period_ticks=args.period,
                db_path=args.db,
                until_tick=until_tick,
                max_lease_ms=args.max_lease_ms,
            )
        except ValueError as exc:
            fail(str(exc))
            return EXIT_USAGE
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        try:
            report = await run_bridge(
                client,
                settings,
                options,
                stop=stop,
                port_label=args.port or "built-in emulator",
                on_ready=lambda _: _announce(settings, options),
            )
        finally:
            for sig in (signal.SIGINT, signal.SIGTERM):
                with contextlib.suppress(Exception):
                    loop.remove_signal_handler(sig)
    _summary(report, as_json=args.json)
    return EXIT_OK


def _announce(settings: MqttSettings, options: BridgeOptions) -> None:
    from bench.mqtt.topics import format_board

    boards = ", ".join(format_board(b) for b in options.boards)
    commands = ", ".join(format_board(b) for b in sorted(options.enable_commands)) or "none"
    print(
        f"bridge: streaming {boards} to {settings.redacted_url()} as pneumo/v1/{options.bench_id}/...; "
        f"commands enabled for: {commands}. Ctrl-C to stop.",
        file=sys.stderr,
        flush=True,
    )


def _summary(report: BridgeReport, *, as_json: bool) -> None:
    from bench.mqtt.topics import format_board

    if as_json:
        print_json(report.as_dict())
        return
    mqtt = report.mqtt
    samples = ", ".join(f"{format_board(b)}: {n}" for b, n in report.samples.items())
    print(f"bridge {report.status}: samples {samples}")
    if mqtt is not None:
        print(
            f"mqtt: published {mqtt.published}, dropped {mqtt.dropped_batches} telemetry batches "
            f"({mqtt.dropped_samples} samples), unsent at close {mqtt.unsent_at_close}, "
            f"reconnects {mqtt.reconnects}"
        )
    if report.db_path is not None:
        print(f"log: {report.db_path} (run {report.run_id})")
