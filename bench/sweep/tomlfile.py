"""Write a parsed campaign back as TOML: the campaign a task runs, re-runnable with ``campaign run``.

The standard library reads TOML but does not write it. This writes exactly what a campaign file holds:
top-level tables (``[campaign]``, ``[gains.position]``-like tables as nested inline tables), arrays of
tables (``[[experiment]]``), strings, booleans, integers, finite floats and arrays of them. Reading the
text back with ``tomllib`` gives the same mapping (tested).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(key: str) -> str:
    return key if BARE_KEY.match(key) else json.dumps(key)


def value(v: Any) -> str:
    """One TOML value (inline tables for mappings)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML cannot hold the non-finite number {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, Mapping):
        inner = ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items())
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(v, Sequence):
        return "[" + ", ".join(value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _is_table_array(v: Any) -> bool:
    if isinstance(v, str) or not isinstance(v, Sequence) or not v:
        return False
    return all(isinstance(x, Mapping) for x in v)


def dumps(data: Mapping[str, Any], header: Sequence[str] = ()) -> str:
    """TOML text of ``data``; ``header`` lines become comments at the top."""
    lines = [f"# {line}" if line else "#" for line in header]
    scalars = {k: v for k, v in data.items() if not isinstance(v, Mapping) and not _is_table_array(v)}
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {value(v)}")
    for k, v in data.items():
        if isinstance(v, Mapping):
            lines.append("")
            lines.append(f"[{_key(k)}]")
            lines.extend(f"{_key(sub)} = {value(x)}" for sub, x in v.items())
    for k, v in data.items():
        if _is_table_array(v):
            for table in v:
                lines.append("")
                lines.append(f"[[{_key(k)}]]")
                lines.extend(f"{_key(sub)} = {value(x)}" for sub, x in table.items())
    return "\n".join(lines) + "\n"
