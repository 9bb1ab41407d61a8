"""``pneumo-bench monitor``: live telemetry of one board in the terminal (Ctrl-C to stop).

It only watches: it is an observer (docs/protocol.md, "Ownership"). It never commands, never feeds a
watchdog and never takes the boards from the program that holds them, so any number of monitors can watch
while ``set``, a campaign or a bridge commands:

- on an emulator it connects to the emulator's observer endpoint (``observe`` in its announcement) and has
  a telemetry stream of its own there, at its own ``--period``;
- on a real serial port (one opener) it opens the port when no other program has it; while one does, it
  watches through that program's MQTT bridge instead: ``monitor --mqtt URL --bench-id ID``;
- on a ``socket://`` port no emulator of this machine announced, it reads the board's registers every
  refresh instead of configuring the stream (which is the holder's).

A lockstep device runs only while its holder grants ticks: watched alone, it stands still (and monitor says
so).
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
    note,
    print_json,
    run,
)
from protocol.constants import TICK_PERIOD_S, FaultBit, Mode, StatusBit, TimeMode
from protocol.values import force_count_to_n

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
        "summary line comes last either way). It only watches (an observer): it never commands and works "
        "while another program holds the board; on an emulator it attaches to its observer endpoint, "
        "through a bridge with --mqtt.",
    )
    add_port_arguments(parser)
    add_board_argument(parser)
    parser.add_argument(
        "--mqtt",
        metavar="URL",
        help="watch through the pneumo-bench bridge (or campaign) publishing on this broker, not a port",
    )
    parser.add_argument(
        "--bench-id", default="bench0", help="with --mqtt: the bench to watch (default %(default)s)"
    )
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
    if args.mqtt is not None:
        if args.port is not None:
            fail("--mqtt watches through a bridge; --port watches the port itself: give one")
            return EXIT_USAGE
        code = run(watch_through_mqtt(args))
        return EXIT_OK if code == EXIT_INTERRUPTED else code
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
    from bench.client.observing import observer_target

    own_stream = True if args.port is None else observer_target(args.port).own_stream
    async with connected(args, observer=True) as (client, _handle):
        if client.time_mode is TimeMode.LOCKSTEP:
            note(
                "the device runs in lockstep: its time advances only while the program that holds it "
                "grants ticks (watched alone, it stands still)"
            )
        stream = client.telemetry(args.board)
        if own_stream:
            await client.configure_stream(args.period, [args.board])
        else:
            note(f"{args.port}: the telemetry stream is the holder's; reading registers every refresh")
        try:
            await _show(client, stream, args, polled=not own_stream)
        finally:
            stream.close()
            if own_stream:
                with contextlib.suppress(Exception):
                    await client.configure_stream(0, [])
    return EXIT_OK


async def _show(
    client: BoardClient, stream: TelemetryStream, args: argparse.Namespace, *, polled: bool = False
) -> None:
    """Show the samples until the duration is over or Ctrl-C; the summary (``--json``) either way."""
    live = sys.stdout.isatty() and not args.json
    try:
        await _follow(client, stream, args, live, polled)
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


async def _follow(
    client: BoardClient, stream: TelemetryStream, args: argparse.Namespace, live: bool, polled: bool
) -> None:
    deadline = None if args.duration is None else time.monotonic() + args.duration
    last: TelemetrySample | None = None
    shown = 0
    while deadline is None or time.monotonic() < deadline:
        if polled:
            import asyncio

            await asyncio.sleep(MONITOR_REFRESH_S)
            sample = await polled_sample(client, args.board)
            last = sample
            if args.json:
                print_json({**sample.as_dict(), "time_s": sample.tick * client.tick_s, "polled": True})
        else:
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


POLLED_REGISTERS: tuple[str, ...] = (
    "MODE",
    "POSITION",
    "FORCE_ADC",
    "PWM_APPLIED",
    "POSITION_SETPOINT",
    "FORCE_SETPOINT",
    "PWM_OPEN_LOOP",
    "STATUS",
    "FAULTS",
    "TICK",
)


async def polled_sample(client: BoardClient, board: int) -> TelemetrySample:
    """A sample made of one read of the board's registers (when the stream is not this program's): the
    setpoint in the unit of the mode, as telemetry has it (in compliance the target in mm: r_F is only in
    telemetry)."""
    from bench.records import TelemetrySample as Sample

    raw = await client.read(board, POLLED_REGISTERS)
    mode = int(raw["MODE"])
    setpoint_register = {
        Mode.POSITION: "POSITION_SETPOINT",
        Mode.COMPLIANCE: "POSITION_SETPOINT",
        Mode.FORCE: "FORCE_SETPOINT",
        Mode.OPEN_LOOP: "PWM_OPEN_LOOP",
    }.get(mode)
    return Sample(
        board=board,
        tick=int(raw["TICK"]),
        position_mm=float(raw["POSITION"]),
        force_n=round(force_count_to_n(int(raw["FORCE_ADC"])), 4),
        pwm=int(raw["PWM_APPLIED"]),
        setpoint=0.0 if setpoint_register is None else float(raw[setpoint_register]),
        mode=mode,
        status=int(raw["STATUS"]),
        faults=int(raw["FAULTS"]),
        seq=0,
    )


async def watch_through_mqtt(args: argparse.Namespace) -> int:
    """``monitor --mqtt``: the board's telemetry from the broker, shown as from a port."""
    from bench.mqtt.observe import MqttObserveError, telemetry_batches
    from bench.mqtt.settings import MqttUrlError, parse_mqtt_url
    from bench.mqtt.topics import TopicError, Topics

    try:
        settings = parse_mqtt_url(args.mqtt)
        topic = Topics(args.bench_id).telemetry(args.board)
    except (MqttUrlError, TopicError) as exc:
        fail(str(exc))
        return EXIT_USAGE
    live = sys.stdout.isatty() and not args.json
    received = lost = 0
    note(f"watching {topic} on {settings.redacted_url()}; Ctrl-C stops")
    try:
        async with (
            telemetry_batches(settings, args.bench_id, args.board) as batches,
            contextlib.AsyncExitStack() as stack,
        ):
            if args.duration is not None:
                import asyncio

                await stack.enter_async_context(_quietly_after(asyncio.timeout(args.duration)))
            async for batch in batches:
                lost += batch.lost_samples
                for sample in batch.samples:
                    received += 1
                    if args.json:
                        print_json({**sample.as_dict(), "time_s": sample.tick * TICK_PERIOD_S})
                if not args.json and batch.samples:
                    line = format_sample(batch.samples[-1], TICK_PERIOD_S, lost, 0)
                    print(f"\r{line}" if live else line, end="" if live else "\n", flush=True)
    except MqttObserveError as exc:
        fail(str(exc))
        return 1
    finally:
        if live:
            print()
        if args.json:
            summary = {"board": args.board, "samples": received, "link_lost": lost, "source": topic}
            print_json({"summary": summary})
    return EXIT_OK


@contextlib.asynccontextmanager
async def _quietly_after(timeout: Any) -> Any:
    """A timeout that ends the block without an error (``--duration``)."""
    try:
        async with timeout:
            yield
    except TimeoutError:
        pass
