"""Helpers of the sweep tests: the short base campaign, sweep files written on the fly, child processes that
run this checkout."""

from __future__ import annotations

import os
import socket
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHORT_CAMPAIGN = Path(__file__).resolve().parent / "short_campaign.toml"


def sweep_file(folder: Path, body: str, *, name: str = "t", experiment: str = "pstep") -> Path:
    """A sweep file on one experiment of the short campaign; ``body`` goes on in its [sweep] table."""
    text = textwrap.dedent(
        f"""
            [sweep]
            name = "{name}"
            campaign = "{SHORT_CAMPAIGN}"
            experiments = ["{experiment}"]
            """
    ) + textwrap.dedent(body)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def child_env() -> dict[str, str]:
    """This checkout first on the path of child processes (not an installed copy of the package)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return env


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
