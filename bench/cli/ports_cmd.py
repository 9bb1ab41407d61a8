"""``pneumo-bench ports``: the serial ports of this machine and the emulators running on it.

Serial ports come from pyserial's ``serial.tools.list_ports`` (device, description, USB vendor:product id,
serial number, and the stable ``/dev/serial/by-id`` name when there is one); a running emulator is listed by
the link it announced (``pneumo-emulator`` writes where it listens into its runtime folder). A pty is not a
serial port to the system, so the emulator's link is the way to find it.
"""

from __future__ import annotations

import argparse

from bench.cli.common import EXIT_OK, print_json

NAME = "ports"
HELP = "list serial ports (USB ids, /dev/serial/by-id names) and running emulators"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(NAME, help=HELP, description=__doc__.split("\n\n", 1)[1])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from bench.transport.ports import list_ports, port_lines

    listing = list_ports()
    if args.json:
        print_json(listing.as_dict())
    else:
        for line in port_lines(listing):
            print(line)
    return EXIT_OK
