"""``pneumo-bench monitor``: live telemetry of one board in the terminal (Ctrl-C to stop).

It watches and does not hold the board: frames to the bridge feed no board's watchdog (docs/protocol.md,
"Ownership"), so a board nobody holds goes idle as it would unwatched. When the device runs in lockstep it
grants credit at the wall-clock pace so that the emulator runs in real time while watched.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from typing import TYPE_CHECKING, Any

from bench.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    add_board_argument,
    add_port_arguments,
    connected,
    fail,
    pace_lockstep,
    print_json,
    run,
    stop_task,
)
from protocol.constants import FaultBit, Mode, StatusBit, TimeMode

if TYPE_CHECKING:
    from bench.client import BoardClient, TelemetrySample, TelemetryStream

NAME = "monitor"
HELP = "live telemetry of a board (Ctrl-C to stop)"

MONITOR_REFRESH_S: float = 0.1
"""How often ``monitor`` redraws its line."""

DEFAULT_MONITOR_PERIOD_TICKS: int = 1
"""Telemetry period ``monitor`` asks for when the user gives none (every tick, 100 Hz)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Stream a board's telemetry and show it live; Ctrl-C stops (exit 0; with --json the "
        "summary line comes last either way). It only watches: the board stays under the control of whoever "
        "holds it.",
    )
    add_port_arguments(parser)
    add_board_argument(parser)
    parser.add_argument(
        "--period",
        type=int,
        default=DEFAULT_MONITOR_PERIOD_TICKS,
        help="telemetry period in device ticks of 10 ms (default %(default)s)",
    )
    parser.add_argument("--duration", type=float, help="stop after this many seconds (default: until Ctrl-C)")
    parser.add_argument("--json", action="store_true", help="one JSON object per sample, then a summary line")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if not 1 <= args.period <= 0xFFFF:
        fail(f"--period must be 1..65535 ticks, got {args.period}")
        return EXIT_USAGE
    if args.duration is not None and args.duration <= 0:
        fail(f"--duration must be positive, got {args.duration}")
        return EXIT_USAGE
    code = run(_monitor(args))
    return EXIT_OK if code == EXIT_INTERRUPTED else code  # Ctrl-C is how monitor is meant to end


def _flag_names(bits: int, flags: type[StatusBit] | type[FaultBit]) -> str:
    return ",".join(flag.name.lower() for flag in flags if bits & flag and flag.name) or "-"


def _mode_name(mode: int) -> str:
    try:
        return Mode(mode).name.lower()
    except ValueError:
        return str(mode)


def format_sample(sample: TelemetrySample, tick_s: float, lost: int, dropped: int) -> str:
    """One human line for a sample (units in the text)."""
    return (
        f"tick {sample.tick:>9}  t {sample.tick * tick_s:9.2f} s  {_mode_name(sample.mode):<10}"
        f" pos {sample.position_mm:7.2f} mm  force {sample.force_n:7.2f} N  pwm {sample.pwm:4d}"
        f"  setpoint {sample.setpoint:8.2f}  status {_flag_names(sample.status, StatusBit)}"
        f"  faults {_flag_names(sample.faults, FaultBit)}  lost {lost}  dropped {dropped}"
    )


async def _monitor(args: argparse.Namespace) -> int:
    async with connected(args) as (client, _handle):
        stream = client.telemetry(args.board)
        await client.configure_stream(args.period, [args.board])
        pacer = None
        if client.time_mode is TimeMode.LOCKSTEP:
            pacer = pace_lockstep(client, MONITOR_REFRESH_S)
        try:
            await _show(client, stream, args)
        finally:
            await stop_task(pacer)
            stream.close()
            with contextlib.suppress(Exception):
                await client.configure_stream(0, [])
    return EXIT_OK


async def _show(client: BoardClient, stream: TelemetryStream, args: argparse.Namespace) -> None:
    """Show the samples until the duration is over or Ctrl-C; the summary (``--json``) either way."""
    live = sys.stdout.isatty() and not args.json
    try:
        await _follow(client, stream, args, live)
    finally:
        if live:
            print()
        if args.json:
            stats = client.telemetry_stats()
            print_json(
                {
                    "summary": {
                        "board": args.board,
                        "samples": stream.delivered,
                        "received": stream.received,
                        "link_lost": stream.link_lost,
                        "dropped": stream.dropped,
                        "frames_lost": stats.frames_lost,
                    }
                }
            )


async def _follow(client: BoardClient, stream: TelemetryStream, args: argparse.Namespace, live: bool) -> None:
    deadline = None if args.duration is None else time.monotonic() + args.duration
    last: TelemetrySample | None = None
    shown = 0
    while deadline is None or time.monotonic() < deadline:
        with contextlib.suppress(TimeoutError):
            sample = await stream.get(MONITOR_REFRESH_S)
            while sample is not None:
                last = sample
                if args.json:
                    record: dict[str, Any] = sample.as_dict()
                    record["time_s"] = sample.tick * client.tick_s
                    print_json(record)
                sample = stream.get_nowait()
        await client.device_tick()  # notices a device that stopped (the link's end) between samples
        if last is not None and not args.json and last.tick != shown:
            shown = last.tick
            line = format_sample(last, client.tick_s, stream.link_lost, stream.dropped)
            print(f"\r{line}" if live else line, end="" if live else "\n", flush=True)
