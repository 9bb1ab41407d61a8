"""Where a sweep's results live::

results/sweeps/<name>-<UTC time>/
    sweep.toml      the sweep file as it was run (resume and report read this copy)
    campaign.toml   its base campaign, likewise
    plant-files/    the plant parameter files the base campaign names, likewise
    sweep.json      the manifest: sources and hashes, code and firmware versions, the parameters' types,
                    the metrics, the nominal run, each run or resume of the sweep
    rows/           the rows, Parquet (bench.sweep.store)
    traces/         the kept tasks' samples, Parquet partitioned by task id
    report.md, report.html, summary.json, figures/, rerun/   (bench.sweep.report)
"""

from __future__ import annotations

import json
import os
import shutil
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench.sweep.errors import SweepError
from bench.sweep.spec import SweepSpec, load_sweep

SWEEP_COPY = "sweep.toml"
CAMPAIGN_COPY = "campaign.toml"
PLANT_FILES_DIR = "plant-files"
MANIFEST = "sweep.json"
DEFAULT_SWEEPS_ROOT = Path("results") / "sweeps"


def default_out_dir(spec: SweepSpec, root: Path = DEFAULT_SWEEPS_ROOT, now: datetime | None = None) -> Path:
    """``results/sweeps/<name>-<UTC timestamp>/``."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%d-%H%M%S")
    return root / f"{spec.name}-{stamp}"


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


class SweepDir:
    """One sweep's results directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST

    @property
    def sweep_copy(self) -> Path:
        return self.root / SWEEP_COPY

    @property
    def campaign_copy(self) -> Path:
        return self.root / CAMPAIGN_COPY

    @classmethod
    def check_free(cls, root: Path) -> None:
        """Refuse a directory that already holds a sweep (before anything is run)."""
        try:
            held = (Path(root) / MANIFEST).exists()
        except OSError as exc:  # a name too long for the file system, a component that is a file
            raise SweepError(root, "", f"cannot be used as the sweep's folder: {exc.strerror}") from None
        if held:
            raise SweepError(root, "", "already holds a sweep's results: use 'sweep resume' on it")

    @classmethod
    def create(cls, root: Path, spec: SweepSpec, manifest: dict[str, Any]) -> SweepDir:
        """Make the directory, copy the sweep and campaign files (and the plant parameter files the
        campaign names) into it and write the manifest; a folder that cannot be made is refused."""
        cls.check_free(root)
        out = cls(root)
        try:
            out.root.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(spec.path, out.sweep_copy)
            shutil.copyfile(spec.campaign_path, out.campaign_copy)
            copies: dict[str, str] = {}
            for i, (name, path) in enumerate(spec.campaign.plant_files.items()):
                (out.root / PLANT_FILES_DIR).mkdir(exist_ok=True)
                copies[name] = f"{PLANT_FILES_DIR}/{i}-{path.name}"
                shutil.copyfile(path, out.root / copies[name])
            out.write_manifest({**manifest, "plant_files": copies})
        except OSError as exc:
            reason = f"cannot be used as the sweep's folder: {exc.strerror or exc}"
            raise SweepError(root, "", reason) from None
        return out

    @classmethod
    def open(cls, root: Path) -> SweepDir:
        out = cls(root)
        if not out.manifest_path.exists() or not out.sweep_copy.exists() or not out.campaign_copy.exists():
            raise SweepError(out.root, "", f"not a sweep results directory (no {MANIFEST})")
        return out

    def manifest(self) -> dict[str, Any]:
        try:
            return dict(json.loads(self.manifest_path.read_text()))
        except (OSError, ValueError) as exc:
            raise SweepError(self.manifest_path, "", f"unreadable: {exc}") from None

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        """Replace the manifest (a temporary file renamed over it: never half written)."""
        tmp = self.manifest_path.with_name(f".{MANIFEST}.tmp")
        tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False) + "\n")
        os.replace(tmp, self.manifest_path)

    def load_spec(self) -> SweepSpec:
        """The sweep as this directory holds it (its own copies of both files, its task budget)."""
        manifest = self.manifest()
        files = {name: self.root / rel for name, rel in (manifest.get("plant_files") or {}).items()}
        return load_sweep(
            self.sweep_copy,
            campaign_path=self.campaign_copy,
            max_tasks=manifest.get("max_tasks"),
            plant_files=files,
        )
