"""Where a campaign's results live, and which of its runs are already done.

    results/<campaign>-<timestamp>/
        campaign.toml          the campaign file as it was run (resume reads this copy)
        campaign.json          where it came from, its sha256, the port, the emulators' firmware, when it
                               started
        runs/<column>/<experiment>[.<variant>].r<k>.db      one SQLite database per run
        runs/<column>/csv/...  the CSV export of each completed run
        runs/<column>/<stem>.interrupted-<n>.db             earlier attempts that did not complete
        figures/*.png, summary.json, report.md, report.html

The databases are the record: a run is done when its database holds a run with status ``completed``.
"""

from __future__ import annotations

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

    # --- creation and reopening -------------------------------------------------------------------------
    @classmethod
    def create(cls, root: Path, spec: CampaignSpec, port: str | None, firmware: str = "python") -> ResultsDir:
        """Make the directory (it must not hold another campaign) and store the campaign file's copy;
        ``firmware`` is what the built-in emulators run (their ``--firmware``)."""
        out = cls(root)
        if (out.root / CAMPAIGN_INFO).exists():
            raise CampaignError(
                out.root, "", "already holds a campaign's results: use 'campaign resume' on it"
            )
        out.root.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(spec.path, out.campaign_copy)
        info = {
            "name": spec.name,
            "source": str(spec.path.resolve()),
            "sha256": spec.sha256,
            "port": port,
            "firmware": firmware,
            "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "package_version": package_version(),
        }
        out.info_path.write_text(json.dumps(info, indent=2) + "\n")
        return out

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
