"""The calibration numerics stay pure: importing every module of ``bench.calibration`` loads nothing of the
client, the store, the experiments, the workflows, the command line, asyncio or the emulator, nor scipy
(the command line's start-up is long enough without it).

Run in a fresh interpreter, so that what the test session has already imported does not hide an import.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FORBIDDEN = ("bench.client", "bench.store", "bench.experiments", "bench.workflows", "bench.cli", "emulator",
             "asyncio", "matplotlib", "scipy")  # fmt: skip

PROBE = """
import importlib, json, pkgutil, sys
package = importlib.import_module("bench.calibration")
loaded = [package.__name__]
for info in pkgutil.walk_packages(package.__path__, "bench.calibration."):
    loaded.append(importlib.import_module(info.name).__name__)
print(json.dumps({"loaded": loaded, "modules": sorted(sys.modules)}))
"""


def test_the_calibration_numerics_import_nothing_above_them() -> None:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
    }
    done = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    probe = json.loads(done.stdout)
    assert len(probe["loaded"]) >= 9  # every module, not only the package
    bad = [m for m in probe["modules"] if any(m == f or m.startswith(f + ".") for f in FORBIDDEN)]
    assert bad == []
