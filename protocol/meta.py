"""What both programs of the distribution share: its version and the exit codes of their command lines."""

from __future__ import annotations

EXIT_OK: int = 0
EXIT_DEVICE_ERROR: int = 1
EXIT_USAGE: int = 2
EXIT_INTERRUPTED: int = 130
"""128 + SIGINT, the shell's convention for a command stopped with Ctrl-C."""

DISTRIBUTION = "pneumo-hil"


def package_version() -> str:
    """The installed distribution's version, or ``0+unknown`` when run from a bare checkout."""
    from importlib.metadata import PackageNotFoundError, version  # only when asked: it costs tens of ms

    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return "0+unknown"
