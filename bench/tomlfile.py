"""A user's TOML file (a campaign, a sweep, a plant parameter file): read once, its bytes hashed, and an
error that names the file, the key and the reason when it cannot be used.

The loaders of ``bench.campaign`` and ``bench.sweep`` read through :func:`read_toml` (and a plant parameter
file, TOML or JSON, through :func:`read_data`) and raise subclasses of :class:`FileKeyError`, so a bad file
reads the same whichever command it was given to. What is read is bounded before it is parsed: a regular
file of at most :data:`MAX_FILE_BYTES` (a device such as /dev/zero, a pipe or a folder is refused without
reading it), nested at most :data:`MAX_NESTING` tables and arrays deep (the parser and every walk over the
table recurse: a file nested thousands deep would exhaust the stack, not give an answer).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bench.errors import UsageError

MAX_FILE_BYTES: int = 1 << 20
"""Largest file read, bytes: the paper's campaign is 12 kB, a sweep file a few kB."""

MAX_NESTING: int = 16
"""Deepest nesting of tables and arrays in a file (a campaign's deepest key,
``columns.experiment.plant_params.mechanics.mounting``, is five deep)."""

DATA_SUFFIXES: tuple[str, ...] = (".toml", ".json")
"""What :func:`read_data` reads (by the file name's suffix)."""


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


def read_bounded(path: Path, error: type[FileKeyError], limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the regular file at ``path``, at most ``limit`` of them (``error`` otherwise)."""
    try:
        with path.open("rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if stat.S_ISDIR(mode):
                raise error(path, "", "is a folder, not a file")
            if not stat.S_ISREG(mode):
                raise error(path, "", "is not a regular file (a device or a pipe): not read")
            raw = fh.read(limit + 1)
    except FileNotFoundError:
        raise error(path, "", "no such file") from None
    except IsADirectoryError:
        raise error(path, "", "is a folder, not a file") from None
    except OSError as exc:
        raise error(path, "", f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > limit:
        raise error(path, "", f"is larger than {limit // 1024} kB: not a file of this kind")
    return raw


def nesting_error(data: Any, limit: int = MAX_NESTING) -> str | None:
    """The dotted key of the first value nested deeper than ``limit`` tables and arrays, or None. Walked
    with an explicit stack (no recursion)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, key, depth = stack.pop()
        if isinstance(value, Mapping):
            children = [(v, f"{key}.{k}" if key else str(k)) for k, v in value.items()]
        elif isinstance(value, list):
            children = [(v, f"{key}[{i}]") for i, v in enumerate(value)]
        else:
            continue
        if depth >= limit and children:
            return key
        stack.extend((v, k, depth + 1) for v, k in children)
    return None


def _check_nesting(data: Any, path: Path, error: type[FileKeyError]) -> None:
    deep = nesting_error(data)
    if deep is not None:
        raise error(path, deep, f"nested more than {MAX_NESTING} tables or arrays deep")


HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
ASSIGNMENT = re.compile(r"^\s*([A-Za-z0-9_.\-\"' ]+?)\s*=")


def deep_value(text: str, limit: int = MAX_NESTING) -> tuple[str, int] | None:
    """(dotted key, line) of the first value in TOML ``text`` whose arrays and inline tables nest deeper
    than ``limit``, or None: a scan of the brackets outside strings and comments, so that such a file is
    refused before the parser recurses into it."""
    table = ""
    key = ""
    depth = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if depth == 0:
            if m := HEADER.match(line):
                table = m.group(1).replace(" ", "")
                continue
            m = ASSIGNMENT.match(line)
            if m is None:
                continue
            name = m.group(1).strip().replace(" ", "")
            key = f"{table}.{name}" if table else name
            line = line[m.end() :]
        quote = ""
        i = 0
        while i < len(line):
            ch = line[i]
            if quote:
                if ch == "\\" and quote == '"':
                    i += 1
                elif ch == quote:
                    quote = ""
            elif ch in "\"'":
                quote = ch
            elif ch == "#":
                break
            elif ch in "[{":
                depth += 1
                if depth > limit:
                    return key, number
            elif ch in "]}":
                depth = max(0, depth - 1)
            i += 1
    return None


def parse_toml(raw: bytes, path: Path, error: type[FileKeyError]) -> dict[str, Any]:
    """The table of TOML ``raw`` (from ``path``), decoded, bounded in depth and parsed (``error``)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(path, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    too_deep = f"nested more than {MAX_NESTING} arrays or inline tables deep"
    if (deep := deep_value(text)) is not None:
        raise error(path, deep[0], f"{too_deep} (line {deep[1]})")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(path, "", f"not valid TOML: {exc}") from None
    except RecursionError:  # a nesting the scan above did not see
        raise error(path, "", too_deep) from None
    _check_nesting(data, path, error)
    return data


def read_toml(path: Path, error: type[FileKeyError]) -> tuple[dict[str, Any], str]:
    """The table of the TOML file at ``path`` and the SHA-256 of its bytes (the same read: what is parsed is
    what is hashed); ``error`` raised for a missing, unreadable, oversized, non-UTF-8, invalid or too deeply
    nested file."""
    raw = read_bounded(path, error)
    return parse_toml(raw, path, error), hashlib.sha256(raw).hexdigest()


def read_data(path: Path, error: type[FileKeyError]) -> tuple[dict[str, Any], str]:
    """A TOML or JSON file (by its suffix) holding one table, and the SHA-256 of its bytes; the same
    bounds as :func:`read_toml`."""
    suffix = path.suffix.lower()
    if suffix not in DATA_SUFFIXES:
        raise error(path, "", f"must be a .toml or .json file, got {path.name!r}")
    raw = read_bounded(path, error)
    if suffix == ".toml":
        return parse_toml(raw, path, error), hashlib.sha256(raw).hexdigest()
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(path, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except RecursionError:
        raise error(path, "", f"nested more than {MAX_NESTING} objects or arrays deep") from None
    except ValueError as exc:
        raise error(path, "", f"not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise error(path, "", f"must hold one JSON object, got {type(data).__name__}")
    _check_nesting(data, path, error)
    return data, hashlib.sha256(raw).hexdigest()
