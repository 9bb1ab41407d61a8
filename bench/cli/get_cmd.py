"""``pneumo-bench get``: read registers by name, in the register table's engineering units.

    pneumo-bench get --port URL [--board ADDR] REG [REG...] [--json] [--raw]
    pneumo-bench get --port URL --all
    pneumo-bench get --mqtt URL [--bench-id ID] [--board ADDR] REG [REG...]

It only reads: on an emulator it attaches as an observer (its observer endpoint), so it works while another
program holds the board and changes nothing there; on a real serial port it opens the port when no other
program has it (a read at a board's address then counts as a frame for that board, once). Through
``--mqtt`` it asks a running ``pneumo-bench bridge`` to read for it (docs/mqtt.md, "Reads"), the way to read
a board whose serial port another program holds. ``--board`` may name the bridge (0x01) or the fixture
(0x7E) as well as an actuator board. The beside-command that writes is ``set --reg NAME=VALUE``.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from bench.cli.common import (
    EXIT_OK,
    EXIT_USAGE,
    add_port_arguments,
    address,
    connected,
    fail,
    note,
    print_json,
    run,
)
from bench.errors import UsageError
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS
from protocol.registers import registers as table_of

if TYPE_CHECKING:
    from protocol.register_model import Register

NAME = "get"
HELP = "read registers by name (engineering units); never commands"

MQTT_READ_TIMEOUT_S: float = 5.0
"""How long ``get --mqtt`` waits for the bridge's answer."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from bench.mqtt.topics import DEFAULT_BENCH_ID

    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Read registers of a board by name, in the register table's units (set --reg writes "
        "them). It attaches as an observer: it works while another program holds the board and never "
        "commands it.",
    )
    parser.add_argument("registers", nargs="*", metavar="REG", help="register names (any case)")
    parser.add_argument("--all", action="store_true", help="every readable register of the device")
    parser.add_argument(
        "--board",
        type=address,
        default=DEFAULT_ACTUATOR_ADDRESS,
        help="device address: an actuator board (default 0x%(default)02X), the bridge 0x01, the fixture 0x7E",
    )
    parser.add_argument("--raw", action="store_true", help="the raw integers the device holds, too")
    parser.add_argument("--json", action="store_true", help="one JSON object: values, units (and raw)")
    parser.add_argument(
        "--mqtt",
        metavar="URL",
        help="read through the pneumo-bench bridge publishing on this broker instead of a port",
    )
    parser.add_argument("--bench-id", default=DEFAULT_BENCH_ID, help="with --mqtt: the bench (%(default)s)")
    add_port_arguments(parser)
    parser.set_defaults(func=_main)


def wanted_registers(board: int, names: list[str], every: bool) -> list[Register]:
    """The registers to read, resolved against the table before anything is opened (UsageError)."""
    from bench.client import convert

    if every and names:
        raise UsageError("give register names or --all, not both")
    if every:
        return [reg for reg in table_of(convert.device_kind(board)) if reg.readable]
    if not names:
        raise UsageError("name at least one register (e.g. get POSITION KS), or --all")
    try:
        return convert.readable(board, [name.upper() for name in names])
    except UsageError as exc:
        known = [reg.name for reg in table_of(convert.device_kind(board))]
        close = _close_names(names, known)
        raise UsageError(f"{exc}{close}") from None


def _close_names(names: list[str], known: list[str]) -> str:
    import difflib

    for name in names:
        if name.upper() not in known:
            matches = difflib.get_close_matches(name.upper(), known, n=3)
            if matches:
                return f" (did you mean {', '.join(matches)}?)"
    return ""


def _main(args: argparse.Namespace) -> int:
    try:
        regs = wanted_registers(args.board, args.registers, args.all)
        if args.mqtt is not None and args.port is not None:
            raise UsageError("--mqtt reads through a bridge; --port reads the port itself: give one")
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    if args.mqtt is not None:
        return _through_mqtt(args, regs)
    return run(_get(args, regs))


async def _get(args: argparse.Namespace, regs: list[Register]) -> int:
    from bench.client import convert

    if args.port is None:
        note("no --port: this reads a built-in emulator started for it (its registers are the defaults)")
    async with connected(args, observer=True) as (client, _handle):
        raw = await client.read_raw(args.board, [reg.name for reg in regs])
        tick = client.latest_tick if client.latest_tick is not None else await client.device_tick()
    values = {reg.name: convert.engineering(reg, raw[reg.name]) for reg in regs}
    show(args, regs, values, raw, tick)
    return EXIT_OK


def show(
    args: argparse.Namespace,
    regs: list[Register],
    values: dict[str, float | int],
    raw: dict[str, int],
    tick: int | None,
) -> None:
    """Print what was read (a table, or one JSON object)."""
    if args.json:
        record: dict[str, Any] = {
            "board": f"0x{args.board:02X}",
            "tick": tick,
            "registers": values,
            "units": {reg.name: reg.unit for reg in regs},
        }
        if args.raw:
            record["raw"] = raw
        print_json(record)
        return
    where = f" at tick {tick}" if tick is not None else ""
    print(f"0x{args.board:02X}{where}:")
    width = max(len(reg.name) for reg in regs)
    for reg in regs:
        text = format_value(reg, values[reg.name])
        extra = f"  (raw {raw[reg.name]})" if args.raw else ""
        print(f"  {reg.name:<{width}}  {text}{extra}")


def format_value(reg: Register, value: float | int) -> str:
    """A value with as many decimals as its register's resolution, and its unit."""
    decimals = 0 if reg.scale >= 1 else max(0, math.ceil(-math.log10(reg.scale) - 1e-9))
    number = f"{value:.{decimals}f}" if isinstance(value, float) else str(value)
    return f"{number} {reg.unit}".rstrip()


def _through_mqtt(args: argparse.Namespace, regs: list[Register]) -> int:
    from bench.client import convert
    from bench.mqtt.observe import MqttObserveError, read_through_bridge
    from bench.mqtt.settings import MqttUrlError, parse_mqtt_url

    try:
        settings = parse_mqtt_url(args.mqtt)
    except MqttUrlError as exc:
        fail(str(exc))
        return EXIT_USAGE

    async def read() -> int:
        try:
            answer = await read_through_bridge(
                settings, args.bench_id, args.board, [reg.name for reg in regs], MQTT_READ_TIMEOUT_S
            )
        except MqttObserveError as exc:
            fail(str(exc))
            return exc.exit_code
        raw = {name: int(value) for name, value in answer["raw"].items()}
        values = {reg.name: convert.engineering(reg, raw[reg.name]) for reg in regs}
        show(args, regs, values, raw, answer.get("tick"))
        return EXIT_OK

    return run(read())
