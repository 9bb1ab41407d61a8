"""Load and save plant parameter dataclasses as TOML or JSON (validated once, at the edge).

A parameter set is a frozen dataclass whose fields are numbers, strings, booleans, tuples of numbers or
nested parameter dataclasses (one level: TOML tables). Unknown keys are refused naming the key, missing
keys keep their defaults, and every value is type-checked before the dataclass validates its ranges.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import typing
from pathlib import Path
from typing import Any, TypeVar

from emulator.plant.validation import InvalidParameterError

T = TypeVar("T")


def _convert(name: str, hint: Any, value: Any) -> Any:
    """Check ``value`` against the field type ``hint`` and return it in the field's type."""
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise InvalidParameterError(name, f"must be a table, got {value!r}")
        return from_mapping(hint, value, prefix=f"{name}.")
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InvalidParameterError(name, f"must be a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidParameterError(name, f"must be an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise InvalidParameterError(name, f"must be true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise InvalidParameterError(name, f"must be a string, got {value!r}")
        return value
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, list | tuple):
            raise InvalidParameterError(name, f"must be a list of numbers, got {value!r}")
        return tuple(_convert(f"{name}[{i}]", float, v) for i, v in enumerate(value))
    raise TypeError(f"unsupported parameter field type {hint!r} for {name}")  # a programming error


def from_mapping(cls: type[T], data: dict[str, Any], prefix: str = "") -> T:
    """Build the parameter dataclass ``cls`` from a (parsed TOML/JSON) mapping, validating every value."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    data = _expand_aliases(cls, data, prefix)
    for key in data:
        if key not in names:
            raise InvalidParameterError(f"{prefix}{key}", f"unknown parameter (known: {sorted(names)})")
    kwargs = {key: _convert(f"{prefix}{key}", hints[key], value) for key, value in data.items()}
    try:
        return cls(**kwargs)
    except InvalidParameterError as exc:
        if prefix and not exc.name.startswith(prefix):
            raise InvalidParameterError(f"{prefix}{exc.name}", str(exc).split(": ", 1)[1]) from None
        raise


def _expand_aliases(cls: type, data: dict[str, Any], prefix: str) -> dict[str, Any]:
    """``data`` with the keys of ``cls.ALIASES`` (an earlier file's key -> the fields it sets) replaced by
    the fields they stand for; a file that gives both an alias and one of its fields is refused."""
    aliases: dict[str, tuple[str, ...]] = getattr(cls, "ALIASES", {})
    if not any(key in aliases for key in data):
        return data
    out = {k: v for k, v in data.items() if k not in aliases}
    for key, fields in aliases.items():
        if key not in data:
            continue
        for name in fields:
            if name in data:
                raise InvalidParameterError(f"{prefix}{name}", f"given twice: also by {prefix}{key}")
            out[name] = data[key]
    return out


def to_mapping(params: Any) -> dict[str, Any]:
    """The plain mapping (tables for nested dataclasses, lists for tuples) of a parameter dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_mapping(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write a non-finite value {value!r} to TOML")
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def dumps_toml(mapping: dict[str, Any]) -> str:
    """TOML text of a mapping of scalars, lists and one level of tables (what :func:`to_mapping` gives)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in mapping.items() if not isinstance(v, dict)]
    for key, table in mapping.items():
        if isinstance(table, dict):
            lines.append("")
            lines.append(f"[{key}]")
            for k, v in table.items():
                if isinstance(v, dict):
                    raise TypeError(f"nested table {key}.{k} is not supported")
                lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def read_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a ``.toml`` or ``.json`` file into a mapping (the suffix chooses the format)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        with path.open("rb") as fh:
            return tomllib.load(fh)
    if suffix == ".json":
        with path.open("r", encoding="utf-8") as fh:
            data = json.load(fh)
        if not isinstance(data, dict):
            raise ValueError(f"{path}: a plant parameter file must hold a JSON object")
        return data
    raise ValueError(f"{path}: plant parameter files must end in .toml or .json, not {suffix!r}")


def write_mapping(path: str | Path, mapping: dict[str, Any]) -> None:
    """Write a mapping as ``.toml`` or ``.json`` (the suffix chooses the format)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        path.write_text(dumps_toml(mapping), encoding="utf-8")
    elif suffix == ".json":
        path.write_text(json.dumps(mapping, indent=2) + "\n", encoding="utf-8")
    else:
        raise ValueError(f"{path}: plant parameter files must end in .toml or .json, not {suffix!r}")
