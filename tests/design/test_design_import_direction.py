"""The numerics stay pure: importing every module of ``bench.identify`` and ``bench.design`` loads nothing
of the client, the store, the experiments, the workflows, the command line or matplotlib.

Run in a fresh interpreter, so that what the test session has already imported does not hide an import.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NUMERICS = ("bench.identify", "bench.design")
FORBIDDEN = (
    "bench.client",
    "bench.store",
    "bench.experiments",
    "bench.workflows",
    "bench.cli",
    "matplotlib",
)

PROBE = """
import importlib, json, pkgutil, sys
loaded = []
for name in sys.argv[1:]:
    package = importlib.import_module(name)
    loaded.append(package.__name__)
    for info in pkgutil.walk_packages(package.__path__, name + "."):
        loaded.append(importlib.import_module(info.name).__name__)
print(json.dumps({"loaded": loaded, "modules": sorted(sys.modules)}))
"""


def _probe(*packages: str) -> dict[str, list[str]]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
    }
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *packages],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    result: dict[str, list[str]] = json.loads(done.stdout)
    return result


@pytest.mark.parametrize("package", NUMERICS)
def test_the_numerics_import_nothing_above_them(package: str) -> None:
    probe = _probe(package)
    assert len(probe["loaded"]) > 5  # every module of the package was imported, not only its __init__
    above = [m for m in probe["modules"] if any(m == f or m.startswith(f + ".") for f in FORBIDDEN)]
    assert above == [], f"importing {package} loads {above}"


def test_the_probe_sees_an_import_from_above() -> None:
    """The same probe on a package that does use the client and the store reports them."""
    modules = _probe("bench.workflows")["modules"]
    assert "bench.client" in modules and "bench.store" in modules and "matplotlib" in modules
