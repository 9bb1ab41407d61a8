"""model.json on disk: write an identified model, read and validate one (the keys:
:mod:`bench.identify.model_file`)."""

from __future__ import annotations

import json
from pathlib import Path

from bench.identify.errors import DataError
from bench.identify.model_file import ModelFile, json_body, model_from_dict


def save_model(path: str | Path, model: ModelFile) -> Path:
    """Write ``model`` as pretty JSON to ``path`` (parents created); returns the path."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(json_body(model), indent=2, allow_nan=False) + "\n")
    return target


def load_model(path: str | Path) -> ModelFile:
    """Read and validate a model JSON file; DataError naming the file and the problem."""
    source = Path(path)
    try:
        text = source.read_text()
    except FileNotFoundError:
        raise DataError(f"model file {str(source)!r} not found") from None
    try:
        body = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(f"model file {str(source)!r} is not valid JSON: {exc}") from None
    return model_from_dict(body, repr(str(source)))
