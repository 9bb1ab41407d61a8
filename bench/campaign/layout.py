"""Where a campaign's results live, and which of its runs are already done.

    results/<campaign>-<timestamp>/
        campaign.toml          the campaign file as it was run (resume reads this copy)
        campaign.json          where it came from, its sha256, the port, the emulators' firmware, when it
                               started
        plant-files/           copies of the plant parameter files it names and of --plant-params
        runs/<column>/<experiment>[.<variant>].r<k>.db      one SQLite database per run
        runs/<column>/csv/...  the CSV export of each completed run
        runs/<column>/<stem>.interrupted-<n>.db             earlier attempts that did not complete
        figures/*.png, summary.json, report.md, report.html

The databases are the record: a run is done when its database holds a run with status ``completed``.
"""

from __future__ import annotations

import contextlib
import json
import shutil
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench.campaign.errors import CampaignError
from bench.campaign.schema import CampaignSpec, RunSpec
from bench.errors import StoreError
from bench.store import RunStore
from bench.store.schema import RUN_STATUS_COMPLETED
from protocol.meta import package_version

CAMPAIGN_COPY = "campaign.toml"
CAMPAIGN_INFO = "campaign.json"
RUNS_DIR = "runs"
CSV_DIR = "csv"
PLANT_FILES_DIR = "plant-files"
RUN_PLANTS_DIR = "plants"
"""The emulator's plant parameter files of the runs (bench.campaign.runner)."""
DEFAULT_RESULTS_ROOT = Path("results")


def default_out_dir(
    spec: CampaignSpec, root: Path = DEFAULT_RESULTS_ROOT, now: datetime | None = None
) -> Path:
    """``results/<campaign>-<UTC timestamp>/``."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%d-%H%M%S")
    return root / f"{spec.name}-{stamp}"


class ResultsDir:
    """One campaign's results directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._created_root = False
        """This process made the folder itself (:meth:`discard_if_unused` may remove it)."""

    # --- creation and reopening -------------------------------------------------------------------------
    @classmethod
    def create(
        cls,
        root: Path,
        spec: CampaignSpec,
        port: str | None,
        plant_file: Path | None = None,
        firmware: str = "python",
        plant_impl: str = "python",
    ) -> ResultsDir:
        """Make the directory (it must not hold another campaign) and store copies of the campaign file, of
        the plant parameter files it names and of ``plant_file`` (``campaign run --plant-params``);
        ``firmware`` is what the built-in emulators run (their ``--firmware``), ``plant_impl`` what integrates
        their physical plants (``--plant-impl``). An unusable folder (a file
        there, a name too long, no permission) is refused naming it."""
        out = cls(root)
        try:
            held = (out.root / CAMPAIGN_INFO).exists()
        except OSError as exc:  # a name too long for the file system, a component that is a file
            raise CampaignError(
                out.root, "", f"cannot be used as the results folder: {exc.strerror}"
            ) from None
        if held:
            raise CampaignError(
                out.root, "", "already holds a campaign's results: use 'campaign resume' on it"
            )
        try:
            out._created_root = not out.root.exists()
            out.root.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(spec.path, out.campaign_copy)
            files = enumerate(spec.plant_files.items())
            copies = {name: out._keep(path, f"{i}-{path.name}") for i, (name, path) in files}
            given = None
            if plant_file is not None:
                given = {
                    "source": str(plant_file.resolve()),
                    "copy": out._keep(plant_file, f"cli-{plant_file.name}"),
                }
            info = {
                "name": spec.name,
                "source": str(spec.path.resolve()),
                "sha256": spec.sha256,
                "port": port,
                "firmware": firmware,
                "plant_impl": plant_impl,
                "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
                "package_version": package_version(),
                "plant_files": copies,
                "plant_params_file": given,
            }
            out.info_path.write_text(json.dumps(info, indent=2) + "\n")
        except OSError as exc:
            out.discard_if_unused()
            raise CampaignError(
                out.root, "", f"cannot be used as the results folder: {exc.strerror or exc}"
            ) from None
        return out

    def _keep(self, path: Path, name: str) -> str:
        """Copy ``path`` into the plant files folder as ``name``; its path relative to the root."""
        folder = self.root / PLANT_FILES_DIR
        folder.mkdir(exist_ok=True)
        shutil.copyfile(path, folder / name)
        return f"{PLANT_FILES_DIR}/{name}"

    def plant_files(self) -> dict[str, Path]:
        """The copies of the plant parameter files the campaign names, by the name it gives them (what
        ``load_campaign(..., plant_files=)`` reads on a resume)."""
        return {name: self.root / rel for name, rel in (self.info().get("plant_files") or {}).items()}

    def plant_params_file(self) -> Path | None:
        """The copy of the run's ``--plant-params`` file (None: it had none)."""
        given = self.info().get("plant_params_file")
        return None if not given else self.root / given["copy"]

    def has_runs(self) -> bool:
        """True when any run database (an attempt set aside included) is in the folder."""
        runs = self.root / RUNS_DIR
        return runs.is_dir() and any(runs.rglob("*.db"))

    def discard_if_unused(self) -> bool:
        """Remove what :meth:`create` (and the runner's set-up) wrote when no run got as far as its
        database: a refused or busy start leaves no results folder behind, so the same command can be
        run again into it. Only a folder created by this object; True when it removed something."""
        if not self._created_root or self.has_runs():
            return False
        for name in (CAMPAIGN_COPY, CAMPAIGN_INFO):
            (self.root / name).unlink(missing_ok=True)
        for name in (PLANT_FILES_DIR, RUN_PLANTS_DIR, RUNS_DIR):
            shutil.rmtree(self.root / name, ignore_errors=True)
        with contextlib.suppress(OSError):  # not empty: something else is in it (a calibration record)
            self.root.rmdir()
        return True

    @classmethod
    def open(cls, root: Path) -> ResultsDir:
        """An existing results directory (refused if it holds no campaign)."""
        out = cls(root)
        if not out.info_path.exists() or not out.campaign_copy.exists():
            raise CampaignError(out.root, "", f"not a campaign results directory (no {CAMPAIGN_INFO})")
        return out

    @property
    def campaign_copy(self) -> Path:
        return self.root / CAMPAIGN_COPY

    @property
    def info_path(self) -> Path:
        return self.root / CAMPAIGN_INFO

    def info(self) -> dict[str, Any]:
        """The campaign.json record."""
        try:
            return dict(json.loads(self.info_path.read_text()))
        except (OSError, ValueError) as exc:
            raise CampaignError(self.info_path, "", f"unreadable: {exc}") from None

    # --- runs -----------------------------------------------------------------------------------------
    def db_path(self, run: RunSpec) -> Path:
        """The database of ``run``."""
        return self.root / RUNS_DIR / run.column / f"{run.file_stem}.db"

    def csv_dir(self, run: RunSpec) -> Path:
        return self.root / RUNS_DIR / run.column / CSV_DIR

    def status(self, run: RunSpec) -> str | None:
        """The status of ``run``'s database (None when there is no usable one)."""
        path = self.db_path(run)
        if not path.exists():
            return None
        try:
            with RunStore.open(path) as store:
                runs = store.runs()
        except StoreError:
            return None
        return runs[-1].status if runs else None

    def completed(self, run: RunSpec) -> bool:
        """True when ``run``'s database holds a completed run."""
        return self.status(run) == RUN_STATUS_COMPLETED

    def set_aside(self, run: RunSpec) -> Path | None:
        """Move an earlier, not completed attempt of ``run`` out of the way (kept, never deleted)."""
        path = self.db_path(run)
        if not path.exists():
            return None
        n = 1
        while (aside := path.with_name(f"{run.file_stem}.interrupted-{n}.db")).exists():
            n += 1
        for suffix in ("", "-wal", "-shm"):
            src = path.with_name(path.name + suffix)
            if src.exists():
                src.rename(aside.with_name(aside.name + suffix))
        return aside
