"""``pneumo-bench set``: change a board's mode, setpoints and any writable register, and hold the board
while it runs.

A board in an active mode goes idle WATCHDOG_MS after the last frame for it (its watchdog; docs/protocol.md,
"Ownership"). ``set`` is that board's owner while it runs: it keeps the watchdog fed, shows the board's live
state, and puts the board idle when it ends (Ctrl-C, or after ``--for SECONDS``). A write that leaves the
board idle (configuration registers, ``--mode idle``) is done at once. A board that must keep running
without a terminal is owned by a campaign, or by the MQTT bridge on a command lease (docs/mqtt.md).

Entering compliance from another mode with a target, ``set`` does what the paper's experiment does: it
enters compliance at the rod's present position (the law starts bumplessly there, with the integrator at
the measured force, so the spring's anchor is where the rod is) and then moves the target, so the rod goes
to the target with the programmed stiffness. It says so, with both positions. A position setpoint or
target outside the board's soft limits (SOFT_MIN, SOFT_MAX) is refused with the range before anything is
written. While it holds the board it streams the board's telemetry: in compliance the live line shows the
force reference r_F of eq (41), which only telemetry carries.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bench.cli.common import (
    EXIT_DEVICE_ERROR,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    add_board_argument,
    add_port_arguments,
    add_register_argument,
    connected,
    fail,
    note,
    pace_lockstep,
    positive_seconds,
    print_json,
    register_values,
    run,
    stop_task,
)
from bench.errors import UsageError
from protocol.constants import MAX_WRITE_REGISTERS, FaultBit, Mode, TimeMode
from protocol.values import force_count_to_n

if TYPE_CHECKING:
    from bench.client import BoardClient, TelemetrySample

NAME = "set"
HELP = "set a board's mode, setpoints or registers, and hold it while it runs"

OWNER = "pneumo-bench set"
"""The name ``set`` holds a board under (what another owner of the same client is told)."""

REFRESH_S: float = 0.2
"""How often the live state is read and shown."""

MODE_SETTLE_TICKS: int = 2
"""Ticks between entering compliance at the rod's position and moving the target: the board enters a new
mode at its next tick, and a target moved before that would be the anchor again."""

TELEMETRY_SAMPLES_KEPT: int = 256
"""Telemetry samples ``set`` queues between two refreshes (it shows the newest; older ones are dropped)."""

MODES: dict[str, Mode] = {
    "idle": Mode.IDLE,
    "open-loop": Mode.OPEN_LOOP,
    "position": Mode.POSITION,
    "force": Mode.FORCE,
    "compliance": Mode.COMPLIANCE,
    "excitation": Mode.EXCITATION,
}

READ_BACK = ("MODE", "POSITION_SETPOINT", "FORCE_SETPOINT", "PWM_OPEN_LOOP", "KS", "KI", "WATCHDOG_MS",
             "POSITION", "STATUS", "FAULTS")  # fmt: skip
LIVE = ("MODE", "POSITION", "FORCE_ADC", "PWM_APPLIED", "POSITION_SETPOINT", "FORCE_SETPOINT", "FAULTS")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description=__doc__.split("\n\n", 1)[1].replace("``", "'"),
    )
    add_port_arguments(parser)
    add_board_argument(parser)
    parser.add_argument("--mode", choices=tuple(MODES), help="control mode")
    parser.add_argument("--setpoint-mm", type=float, help="position setpoint in mm (position mode)")
    parser.add_argument("--target-mm", type=float, help="compliance target position in mm (eq 41)")
    parser.add_argument("--force-n", type=float, help="force setpoint in N (force mode)")
    parser.add_argument("--pwm", type=float, help="open-loop PWM, -255..255")
    parser.add_argument("--ks", type=float, help="compliance stiffness ks in N/mm (eq 41)")
    parser.add_argument("--ki", type=float, help="compliance integral gain kI in N/(mm s) (eq 42)")
    parser.add_argument("--watchdog-ms", type=float, help="host watchdog timeout in ms (0 = off)")
    add_register_argument(parser, "any writable register, written before the setpoints and the mode")
    parser.add_argument("--clear-faults", action="store_true", help="clear every latched fault first")
    parser.add_argument(
        "--for",
        dest="hold_s",
        type=positive_seconds,
        metavar="SECONDS",
        help="hold the board this long (wall time), then put it idle (default: until Ctrl-C)",
    )
    parser.add_argument(
        "--json", action="store_true", help="JSON lines: the registers read back, the live states, a summary"
    )
    parser.set_defaults(func=_main)


def register_values_of(args: argparse.Namespace) -> dict[str, float]:
    """The registers to write in order: ``--reg`` settings, then the setpoints, MODE last (a write applies in
    order). UsageError for contradictory options."""
    if args.setpoint_mm is not None and args.target_mm is not None and args.setpoint_mm != args.target_mm:
        raise UsageError("--setpoint-mm and --target-mm are the same register (POSITION_SETPOINT); give one")
    settings = register_values(args.registers)
    mode = settings.pop("MODE", None)
    values: dict[str, float] = dict(settings)
    position = args.setpoint_mm if args.setpoint_mm is not None else args.target_mm
    for name, value in (
        ("POSITION_SETPOINT", position),
        ("FORCE_SETPOINT", args.force_n),
        ("PWM_OPEN_LOOP", args.pwm),
        ("KS", args.ks),
        ("KI", args.ki),
        ("WATCHDOG_MS", args.watchdog_ms),
    ):
        if value is not None:
            if name in settings and settings[name] != value:
                raise UsageError(f"--reg {name} and its own option give two values; give one")
            values.pop(name, None)
            values[name] = value
    if args.mode is not None:
        if mode is not None and mode != int(MODES[args.mode]):
            raise UsageError("--mode and --reg MODE=... give two modes; give one")
        mode = int(MODES[args.mode])
    if mode is not None:
        values["MODE"] = int(mode)
    return values


def read_back_names(board: int, values: dict[str, float]) -> list[str]:
    """What is read back after the write: the usual state, then every other readable register written."""
    from bench.client import convert

    extra = [name for name in values if name not in READ_BACK and convert.register(board, name).readable]
    return [*READ_BACK, *extra]


def write_batches(values: dict[str, float]) -> list[dict[str, float]]:
    """The writes that apply ``values``: the last one atomic with MODE and as much as fits before it, the
    others (configuration) first, in order, each within one atomic write."""
    items = list(values.items())
    last = items[-MAX_WRITE_REGISTERS:]
    first = items[: len(items) - len(last)]
    batches = [dict(first[i : i + MAX_WRITE_REGISTERS]) for i in range(0, len(first), MAX_WRITE_REGISTERS)]
    return [*batches, dict(last)] if last else batches


def _main(args: argparse.Namespace) -> int:
    try:
        values = register_values_of(args)
        if not values and not args.clear_faults:
            raise UsageError("nothing to set: give --mode, a setpoint or --reg NAME=VALUE (see --help)")
        if values:
            from bench.client import convert

            convert.raw_writes(args.board, values)  # refuse a bad value before connecting to anything
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    code = run(_set(args, values))
    return EXIT_OK if code == EXIT_INTERRUPTED else code  # Ctrl-C is how a held board is let go


def _mode_name(raw: float | int) -> str:
    try:
        return Mode(int(raw)).name.lower()
    except ValueError:
        return str(raw)


def _faults(bits: float | int) -> list[str]:
    return [flag.name.lower() for flag in FaultBit if int(bits) & flag and flag.name]


def _fmt(state: dict[str, Any]) -> str:
    return "  ".join(f"{k}={v}" if isinstance(v, str) else f"{k}={v:g}" for k, v in state.items())


@dataclass
class HoldSummary:
    """What ``set --json`` prints last: how the hold went and how the board was left."""

    board: int
    states: int = 0
    held_s: float = 0.0
    ended: str = "not held (the board was left idle)"
    left_idle: bool | None = None
    faults: list[str] = field(default_factory=list)
    compliance_entry: dict[str, float] | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "board": f"0x{self.board:02X}",
            "states": self.states,
            "held_s": round(self.held_s, 3),
            "ended": self.ended,
            "left_idle": self.left_idle,
            "faults": self.faults,
            "compliance_entry": self.compliance_entry,
        }


async def _set(args: argparse.Namespace, values: dict[str, float]) -> int:
    if args.port is None:
        note("no --port: this drives a built-in emulator, which stops when 'set' ends")
    summary = HoldSummary(args.board)
    try:
        async with connected(args) as (client, _handle):
            await client.claim([args.board], OWNER)
            try:
                return await _write_and_hold(client, args, values, summary)
            finally:
                summary.left_idle = await _let_go(client, args)
    finally:
        if args.json:
            print_json({"summary": summary.as_dict()})


async def check_soft_limits(client: BoardClient, board: int, values: dict[str, float]) -> None:
    """Refuse (UsageError, nothing written) a position setpoint or compliance target outside the board's
    soft limits, which the board would clamp it to."""
    if "POSITION_SETPOINT" not in values:
        return
    limits = await client.read(board, ["SOFT_MIN", "SOFT_MAX"])
    low = float(values.get("SOFT_MIN", limits["SOFT_MIN"]))
    high = float(values.get("SOFT_MAX", limits["SOFT_MAX"]))
    target = float(values["POSITION_SETPOINT"])
    if not low <= target <= high:
        side = "below SOFT_MIN" if target < low else "above SOFT_MAX"
        raise UsageError(
            f"position setpoint {target:g} mm is {side}: the board's soft limits are [{low:.2f}, {high:.2f}] "
            f"mm (SOFT_MIN, SOFT_MAX), it would clamp the setpoint to {min(max(target, low), high):.2f} mm; "
            "nothing was written (change the limits with --reg SOFT_MIN=... if the rig allows)"
        )


async def compliance_anchor(client: BoardClient, board: int, values: dict[str, float]) -> float | None:
    """The rod's position when ``values`` enters compliance with a target from another mode (the position
    to enter at, as the paper's experiment does); None when they do not."""
    if values.get("MODE") != Mode.COMPLIANCE or "POSITION_SETPOINT" not in values:
        return None
    state = await client.read(board, ["MODE", "POSITION"])
    if int(state["MODE"]) == Mode.COMPLIANCE:
        return None  # already in compliance: moving the target is all there is to do
    return round(float(state["POSITION"]), 2)


async def _write_and_hold(
    client: BoardClient, args: argparse.Namespace, values: dict[str, float], summary: HoldSummary
) -> int:
    board = args.board
    if args.clear_faults:
        await client.write(board, {"CLEAR_FAULTS": 0xFF})
    await check_soft_limits(client, board, values)
    anchor = await compliance_anchor(client, board, values)
    tick = await client.device_tick()
    first = values if anchor is None else {**values, "POSITION_SETPOINT": anchor}
    for batch in write_batches(first):
        tick = await client.write(board, batch)
    if anchor is not None:
        target = values["POSITION_SETPOINT"]
        # a mode change takes effect at the board's next tick: the target moves once compliance runs
        await client.run_until_tick(tick + MODE_SETTLE_TICKS)
        tick = await client.write(board, {"POSITION_SETPOINT": target})
        summary.compliance_entry = {"anchor_mm": anchor, "target_mm": target}
        note(
            f"entered compliance at the rod's position {anchor:.2f} mm (the law starts there, at the "
            f"measured force), then moved the target to {target:.2f} mm, as the paper's experiment does"
        )
    state: dict[str, Any] = await client.read(board, read_back_names(board, values))
    running = int(state["MODE"]) != Mode.IDLE
    state["MODE"] = _mode_name(state["MODE"])
    if args.json:
        record = {"board": f"0x{board:02X}", "tick": tick, "written": values, "registers": state}
        if summary.compliance_entry is not None:
            record["compliance_entry"] = summary.compliance_entry
        print_json(record)
    else:
        written = ", ".join(f"{k}={v:g}" for k, v in values.items()) or "nothing (faults cleared)"
        print(f"board 0x{board:02X} at tick {tick}: wrote {written}")
        print("  " + _fmt(state), flush=True)
    if not running:
        return EXIT_OK
    return await _hold(client, args, summary)


def live_state(client: BoardClient, raw: dict[str, Any], sample: TelemetrySample | None) -> dict[str, Any]:
    """One live state from a read of LIVE and the newest telemetry sample (r_F in compliance)."""
    mode = int(raw["MODE"])
    reference = None
    if mode == Mode.COMPLIANCE and sample is not None and sample.mode == Mode.COMPLIANCE:
        reference = sample.setpoint
    return {
        "tick": client.latest_tick,
        "mode": _mode_name(mode),
        "position_mm": raw["POSITION"],
        "force_n": round(force_count_to_n(int(raw["FORCE_ADC"])), 4),
        "pwm": raw["PWM_APPLIED"],
        "position_setpoint_mm": raw["POSITION_SETPOINT"],
        "force_setpoint_n": raw["FORCE_SETPOINT"],
        "force_reference_n": reference,
        "faults": _faults(raw["FAULTS"]),
    }


def live_line(live: dict[str, Any]) -> str:
    """The terminal's live line: in compliance the target and the force reference r_F (eq 41)."""
    if live["mode"] == "compliance":
        reference = live["force_reference_n"]
        r_f = "-" if reference is None else f"{reference:.2f} N"
        targets = f"target {live['position_setpoint_mm']:.2f} mm, r_F {r_f}"
    else:
        targets = f"setpoints {live['position_setpoint_mm']:.2f} mm / {live['force_setpoint_n']:.2f} N"
    return (
        f"{live['mode']:<10} pos {live['position_mm']:7.2f} mm  force {live['force_n']:7.2f} N  "
        f"pwm {live['pwm']:4g}  {targets}  faults {','.join(live['faults']) or '-'}"
    )


async def _hold(client: BoardClient, args: argparse.Namespace, summary: HoldSummary) -> int:
    """Show the live state until the time is up, Ctrl-C, or the board stops on its own (a fault)."""
    import asyncio

    board = args.board
    until = "" if args.hold_s is None else f" for {args.hold_s:g} s"
    note(f"holding board 0x{board:02X}{until}; Ctrl-C puts it idle and ends")
    stream = client.telemetry(board, capacity=TELEMETRY_SAMPLES_KEPT)
    await client.configure_stream(1, [board])
    pacer = pace_lockstep(client, REFRESH_S / 2) if client.time_mode is TimeMode.LOCKSTEP else None
    live_on_tty = sys.stdout.isatty() and not args.json
    started = time.monotonic()
    newest: TelemetrySample | None = None
    summary.ended = "Ctrl-C"
    try:
        while args.hold_s is None or time.monotonic() - started < args.hold_s:
            await asyncio.sleep(REFRESH_S)
            while (sample := stream.get_nowait()) is not None:
                newest = sample
            live = live_state(client, await client.read(board, LIVE), newest)
            summary.states += 1
            summary.faults = live["faults"]
            if args.json:
                print_json({"state": live})
            else:
                line = live_line(live)
                print(f"\r{line}" if live_on_tty else line, end="" if live_on_tty else "\n", flush=True)
            if live["mode"] == _mode_name(Mode.IDLE):
                if live_on_tty:
                    print()
                summary.ended = "the board went idle on its own"
                fail(
                    f"board 0x{board:02X} went idle on its own"
                    + (f" (faults: {', '.join(live['faults'])})" if live["faults"] else "")
                )
                return EXIT_DEVICE_ERROR
        summary.ended = f"--for {args.hold_s:g} s"
    finally:
        summary.held_s = time.monotonic() - started
        await stop_task(pacer)
        stream.close()
        if live_on_tty and summary.states:
            print()
    return EXIT_OK


async def _let_go(client: BoardClient, args: argparse.Namespace) -> bool:
    """Put the board idle, stop its stream and stop holding it (also after Ctrl-C: the writes are shielded
    from the cancellation). True when the board was put idle."""
    import asyncio

    async def idle() -> None:
        await client.write(args.board, {"MODE": int(Mode.IDLE)})
        if client.stream_period_ticks:
            await client.configure_stream(0, [])

    done = False
    try:
        await asyncio.shield(asyncio.ensure_future(idle()))
        done = True
    except asyncio.CancelledError:
        pass
    except Exception as exc:  # the link is gone: the watchdog puts the board idle instead
        note(f"board 0x{args.board:02X} could not be put idle ({exc}); its watchdog will")
    else:
        note(f"board 0x{args.board:02X} is idle")
    finally:
        await client.release([args.board], OWNER)
    return done
