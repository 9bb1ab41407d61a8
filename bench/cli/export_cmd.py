"""``pneumo-bench export RUN.db --csv``: a run database as CSV files for people and spreadsheets."""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.cli.common import EXIT_OK, EXIT_USAGE, fail, print_json
from bench.errors import StoreError

NAME = "export"
HELP = "export a run database to CSV"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Write <stem>-run<id>.csv (samples), -gaps.csv (lost samples) and -meta.json per run. "
        "It reads a file and talks to no board. Exit 2 for a file that is not a run database.",
    )
    parser.add_argument("database", type=Path, metavar="RUN.db", help="run database written by the bench")
    parser.add_argument("--csv", action="store_true", help="export as CSV (the one format for now)")
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="output directory (default: beside the database)"
    )
    parser.add_argument("--json", action="store_true", help="print the files written as JSON")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if not args.csv:
        fail("choose an export format: --csv")
        return EXIT_USAGE
    from bench.store import export_database_csv

    try:
        files = export_database_csv(args.database, args.out)
    except StoreError as exc:  # not a run database, or none there: bad input
        fail(str(exc))
        return EXIT_USAGE
    if args.json:
        print_json({"database": str(args.database), "files": [str(p) for p in files]})
    else:
        for path in files:
            print(path)
    return EXIT_OK
