"""The ``pneumo-bench`` command's entry point: the command line, loaded so that a Ctrl-C while it loads ends
the program with 130 (interrupted, README's exit codes) rather than a KeyboardInterrupt traceback."""

from __future__ import annotations


def main() -> int:
    try:
        from bench.cli import main as command_line
    except KeyboardInterrupt:
        return 130
    return command_line()
