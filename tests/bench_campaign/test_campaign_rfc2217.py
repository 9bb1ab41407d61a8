"""The bench's ``--port rfc2217://...`` runs a campaign on a lockstep emulator reached over RFC 2217, as a
Windows lab reaches it through a COM-port redirector: every run completed with every sample of its window,
no gap, and the emulator reports the campaign's ``--baud`` and pyserial's DTR as it received them; the
RFC 2217 URL names that emulator, so a program that only watches it goes to its observer endpoint."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

from helpers.durability import KILLED_CAMPAIGN
from helpers.processes import ENV, ROOT, bench_argv

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.client.holders import port_key
from bench.client.observing import observer_target
from bench.launcher import emulator_argv, emulator_env
from bench.store import RunStore

BAUD = 230_400


def test_a_campaign_runs_over_rfc2217(tmp_path: Path) -> None:
    out = tmp_path / "out"
    log = tmp_path / "emulator.log"
    argv = emulator_argv(plant="nonlinear", boards=1, seed=2, speed="max")
    with log.open("w") as stderr:
        emulator = subprocess.Popen(
            [*argv, "--listen", "rfc2217://127.0.0.1:0"], stdout=subprocess.PIPE, stderr=stderr, text=True,
            env=emulator_env(),
        )  # fmt: skip
    try:
        assert emulator.stdout is not None
        info = json.loads(emulator.stdout.readline())
        url = info["rfc2217"]
        assert url.startswith("rfc2217://127.0.0.1:")
        assert port_key(url) == f"emulator {emulator.pid}"  # one port with the emulator's other URLs
        assert observer_target(url).url == info["observe"]
        command = ["campaign", "run", str(KILLED_CAMPAIGN), "--port", url, "--baud", str(BAUD)]
        command += ["--out", str(out)]
        done = subprocess.run(
            bench_argv(*command),
            cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=30)
    assert done.returncode == 0, done.stderr[-3000:]
    reported = log.read_text()
    assert f"rfc2217: baud rate {BAUD}" in reported and "DTR on (no effect on the boards)" in reported
    results = ResultsDir.open(out)
    runs = load_campaign(KILLED_CAMPAIGN).runs()
    assert len(runs) == 2
    for run in runs:
        with RunStore.open(results.db_path(run)) as store:
            (record,) = store.runs()
            assert record.status == "completed", run.key
            assert store.sample_count(record.run_id) == run.plan().record.duration, run.key
            assert store.gaps(record.run_id) == [], run.key
