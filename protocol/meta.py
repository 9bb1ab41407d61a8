"""What both programs of the distribution share: its version and the exit codes of their command lines."""

from __future__ import annotations

import os
import sys

EXIT_OK: int = 0
EXIT_DEVICE_ERROR: int = 1
EXIT_USAGE: int = 2
EXIT_INTERRUPTED: int = 130
"""128 + SIGINT, the shell's convention for a command stopped with Ctrl-C."""

DISTRIBUTION = "pneumo-hil"


DIST_INFO_SUFFIX = ".dist-info"
EGG_INFO_SUFFIX = ".egg-info"


def _version_from_dist_info_name() -> str | None:
    """The version in the name of the first ``<name>-<version>.dist-info`` folder on ``sys.path`` (the order
    importlib.metadata searches), or None (also for an egg-info, whose name may lack the version): a listing
    of each folder, without importlib.metadata's imports."""

    name = DISTRIBUTION.replace("-", "_")
    for folder in sys.path:
        try:
            entries = os.listdir(folder or ".")
        except OSError:
            continue
        for entry in entries:
            if entry.startswith(name + "-") and entry.endswith(DIST_INFO_SUFFIX):
                return entry[len(name) + 1 : -len(DIST_INFO_SUFFIX)]
            if entry.startswith(name) and entry.endswith(EGG_INFO_SUFFIX):
                return None
    return None


def package_version() -> str:
    """The installed distribution's version, or ``0+unknown`` when run from a bare checkout."""
    found = _version_from_dist_info_name()
    if found is not None:
        return found
    from importlib.metadata import PackageNotFoundError, version  # only when needed: it costs tens of ms

    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return "0+unknown"
