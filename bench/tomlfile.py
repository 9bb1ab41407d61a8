"""A user's TOML file (a campaign, a sweep): read once, its bytes hashed, and an error that names the file,
the key and the reason when it cannot be used.

The loaders of ``bench.campaign`` and ``bench.sweep`` read through :func:`read_toml` and raise subclasses of
:class:`FileKeyError`, so a bad file reads the same whichever command it was given to.
"""

from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path
from typing import Any

from bench.errors import UsageError


class FileKeyError(UsageError):
    """A file cannot be used; nothing has moved or been written.

    ``key`` is the dotted TOML path of the offending value, e.g. ``experiment[2].target_mm``
    (``experiment[2]`` is the third ``[[experiment]]`` table, counting from 0), or ``""`` for the whole file.
    """

    def __init__(self, path: Path | str, key: str, reason: str) -> None:
        self.path = str(path)
        self.key = key
        self.reason = reason
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {reason}")


def read_toml(path: Path, error: type[FileKeyError]) -> tuple[dict[str, Any], str]:
    """The table of the TOML file at ``path`` and the SHA-256 of its bytes (the same read: what is parsed is
    what is hashed); ``error`` raised for a missing, unreadable, non-UTF-8 or invalid file."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(path, "", "no such file") from None
    except OSError as exc:
        raise error(path, "", f"cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(path, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(path, "", f"not valid TOML: {exc}") from None
    return data, hashlib.sha256(raw).hexdigest()
