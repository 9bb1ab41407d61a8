"""Command line: ``python -m protocol.export c-header|c-tables|markdown [--update FILE] [--check FILE]``.

``c-header`` prints pneumo_protocol.h; ``c-tables --out DIR`` writes the C register tables into DIR;
``markdown`` prints the generated sections of docs/protocol.md, or with ``--update FILE`` rewrites them in
place, or with ``--check FILE`` exits 1 if they are stale.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from protocol.c_header import render_c_header
from protocol.c_tables import write_tables
from protocol.markdown import REGENERATE_COMMAND, render_document_sections, stale_sections, update_document


def main(argv: Sequence[str] | None = None) -> int:
    """Run the exporter; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m protocol.export", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("c-header", help="print the C header (pneumo_protocol.h)")
    tables = sub.add_parser("c-tables", help="write the C register tables (pneumo_tables.h/.c) into DIR")
    tables.add_argument("--out", type=Path, metavar="DIR", required=True)
    md = sub.add_parser("markdown", help="print, update or check the generated sections of docs/protocol.md")
    group = md.add_mutually_exclusive_group()
    group.add_argument("--update", type=Path, metavar="FILE", help="rewrite the generated sections of FILE")
    group.add_argument(
        "--check", type=Path, metavar="FILE", help="exit 1 if FILE's generated sections are stale"
    )
    args = parser.parse_args(argv)

    if args.what == "c-header":
        sys.stdout.write(render_c_header())
        return 0
    if args.what == "c-tables":
        for path in write_tables(args.out):
            print(f"wrote {path}")
        return 0
    if args.update is not None:
        text = args.update.read_text(encoding="utf-8")
        args.update.write_text(update_document(text), encoding="utf-8")
        print(f"updated {args.update}")
        return 0
    if args.check is not None:
        stale = stale_sections(args.check.read_text(encoding="utf-8"))
        if stale:
            print(
                f"{args.check}: stale generated sections {stale}; run `{REGENERATE_COMMAND}`", file=sys.stderr
            )
            return 1
        print(f"{args.check}: generated sections up to date")
        return 0
    sys.stdout.write(render_document_sections())
    return 0


if __name__ == "__main__":
    sys.exit(main())
