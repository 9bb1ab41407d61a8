"""``pneumo-bench info``: who is on the port (bridge, every actuator board on its bus, fixture) and their
state. It only reads: on an emulator it attaches as an observer, so it works while another program holds
the boards (docs/protocol.md, "Ownership")."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from bench.cli.common import (
    EXIT_DEVICE_ERROR,
    EXIT_OK,
    add_port_arguments,
    address,
    connected,
    print_json,
    run,
)
from bench.errors import DeviceError, NoAnswer
from protocol.constants import (
    ACTUATOR_ADDRESS_MAX,
    ACTUATOR_ADDRESS_MIN,
    BRIDGE_ADDRESS,
    ErrorCode,
    FaultBit,
    Mode,
    StatusBit,
    TimeMode,
)
from protocol.values import force_count_to_n

if TYPE_CHECKING:
    from bench.client import BoardClient

NAME = "info"
HELP = "identify the bridge, every actuator board on its bus and the fixture"

ABSENT_CODES: frozenset[int] = frozenset({ErrorCode.NO_SUCH_BOARD, ErrorCode.BUS_TIMEOUT})
"""The bridge's answers for an address where no board is: not there, skip it while scanning."""

BRIDGE_STATE: tuple[str, ...] = (
    "TICK",
    "TIME_MODE",
    "SPEED_X100",
    "TELEMETRY_PERIOD",
    "FRAMES_IN",
    "FRAMES_OUT",
    "CRC_ERRORS",
    "FRAMING_ERRORS",
    "TELEMETRY_DROPPED",
    "SYNC_FAILED",
    "BAUD",
)
BOARD_STATE: tuple[str, ...] = (
    "MODE",
    "CONTROL_LAW",
    "POSITION",
    "FORCE_ADC",
    "PWM_APPLIED",
    "POSITION_SETPOINT",
    "FORCE_SETPOINT",
    "KS",
    "STATUS",
    "FAULTS",
    "WATCHDOG_MS",
    "MAX_TICK_LATENESS_US",
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Identify the bridge, every actuator board on its bus (it probes each actuator address "
        f"0x{ACTUATOR_ADDRESS_MIN:02X}..0x{ACTUATOR_ADDRESS_MAX:02X}) and the simulation fixture; show their "
        "state. Exit 1 when no board answers, or a board named with --board does not.",
    )
    add_port_arguments(parser, default_speed="max")
    parser.add_argument(
        "--board",
        type=address,
        action="append",
        dest="boards_to_show",
        help="show only this actuator board (repeatable; default: every board on the bus)",
    )
    parser.add_argument("--scan", action="store_true", help=argparse.SUPPRESS)  # the default now
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=lambda args: run(_info(args)))


def _names(bits: int, flags: type[StatusBit] | type[FaultBit]) -> list[str]:
    return [flag.name.lower() for flag in flags if bits & flag and flag.name]


async def _board(client: BoardClient, board: int) -> dict[str, Any]:
    identity = await client.identify(board)
    state = await client.read(board, BOARD_STATE)
    return {
        **identity.as_dict(),
        "mode": Mode(int(state["MODE"])).name.lower(),
        "position_mm": state["POSITION"],
        "force_n": round(force_count_to_n(int(state["FORCE_ADC"])), 4),
        "pwm": state["PWM_APPLIED"],
        "position_setpoint_mm": state["POSITION_SETPOINT"],
        "force_setpoint_n": state["FORCE_SETPOINT"],
        "ks_n_per_mm": state["KS"],
        "status": _names(int(state["STATUS"]), StatusBit),
        "faults": _names(int(state["FAULTS"]), FaultBit),
        "watchdog_ms": state["WATCHDOG_MS"],
        "max_tick_lateness_us": state["MAX_TICK_LATENESS_US"],
    }


async def _info(args: argparse.Namespace) -> int:
    async with connected(args, observer=True) as (client, handle):  # it only reads: it never takes a board
        bridge = await client.identify(BRIDGE_ADDRESS)
        state = await client.read(BRIDGE_ADDRESS, BRIDGE_STATE)
        scan = not args.boards_to_show
        if scan:
            candidates = list(range(ACTUATOR_ADDRESS_MIN, ACTUATOR_ADDRESS_MAX + 1))
        else:
            candidates = list(dict.fromkeys(args.boards_to_show))
        boards: list[dict[str, Any]] = []
        missing: list[dict[str, Any]] = []
        for board in candidates:
            try:
                boards.append(await _board(client, board))
            except NoAnswer:
                raise  # the bridge itself went silent: a link problem, not an empty address
            except DeviceError as exc:
                if not scan or exc.code not in ABSENT_CODES:
                    missing.append({"address": f"0x{board:02X}", "error": str(exc)})
        report = {
            "port": args.port or client.url,
            "observed_at": client.url,
            "link": client.link_kind,
            "baud": client.baudrate,
            "bridge": {
                **bridge.as_dict(),
                "tick": state["TICK"],
                "time_mode": TimeMode(int(state["TIME_MODE"])).name.lower(),
                "speed": state["SPEED_X100"],
                "telemetry_period_ticks": state["TELEMETRY_PERIOD"],
                "frames_in": state["FRAMES_IN"],
                "frames_out": state["FRAMES_OUT"],
                "crc_errors": state["CRC_ERRORS"],
                "framing_errors": state["FRAMING_ERRORS"],
                "telemetry_dropped": state["TELEMETRY_DROPPED"],
                "sync_failed": state["SYNC_FAILED"],
            },
            "boards": boards,
            "missing_boards": missing,
            "fixture": await client.fixture_present(),
            "builtin_emulator": handle is not None,
        }
    if args.json:
        print_json(report)
    else:
        _print_human(report)
    return EXIT_DEVICE_ERROR if missing or not boards else EXIT_OK


def _print_human(report: dict[str, Any]) -> None:
    b = report["bridge"]
    where = " (built-in emulator)" if report["builtin_emulator"] else ""
    print(f"port     {report['port']}{where}  [{report['link']}, {report['baud']} baud]")
    print(
        f"bridge   {b['address']}  protocol {b['protocol']}  firmware {b['firmware']}  id {b['board_id']}"
        f"{'  simulated' if b['simulated'] else ''}"
    )
    print(
        f"         tick {b['tick']}  time {b['time_mode']} x{b['speed']:g}"
        f"  stream every {b['telemetry_period_ticks']} ticks"
        f"  frames in/out {b['frames_in']}/{b['frames_out']}  crc errors {b['crc_errors']}"
        f"  framing errors {b['framing_errors']}  telemetry dropped {b['telemetry_dropped']}"
    )
    for d in report["boards"]:
        print(
            f"board    {d['address']}  protocol {d['protocol']}  firmware {d['firmware']}  id {d['board_id']}"
            f"  mode {d['mode']}  position {d['position_mm']:.2f} mm  force {d['force_n']:.1f} N"
            f"  pwm {d['pwm']}"
        )
        print(
            f"         setpoints {d['position_setpoint_mm']:.2f} mm / {d['force_setpoint_n']:.2f} N"
            f"  ks {d['ks_n_per_mm']:g} N/mm  status {','.join(d['status']) or '-'}"
            f"  faults {','.join(d['faults']) or '-'}  watchdog {d['watchdog_ms']} ms"
        )
    for m in report["missing_boards"]:
        print(f"board    {m['address']}  not answering: {m['error']}")
    print(f"fixture  {'present (simulation)' if report['fixture'] else 'absent (real hardware)'}")
