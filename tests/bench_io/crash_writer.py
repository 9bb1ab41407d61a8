"""Child process of the store crash test: writes telemetry-like samples into a run forever.

Usage: python crash_writer.py DB_PATH. Prints ``run <id>`` once, then ``committed <n>`` after every
commit (n = samples committed so far), until it is killed.
"""

from __future__ import annotations

import sys
import time

from bench.records import TelemetrySample
from bench.store import RunStore, SampleWriter, run_metadata


def main(db_path: str) -> None:
    store = RunStore.create(db_path)
    run_id = store.start_run("crash", run_metadata(port="loop://", boards={0x10: {}}), tick_s=0.01)
    print(f"run {run_id}", flush=True)

    def report(samples: int, gaps: int) -> None:
        print(f"committed {samples}", flush=True)

    writer = SampleWriter(db_path, run_id, tick_s=0.01, on_commit=report)
    tick = 0
    while True:
        for _ in range(50):
            writer.add(TelemetrySample(0x10, tick, tick * 0.01, 1.5, tick % 255, 100.0, 2, 1, 0, tick % 256))
            tick += 1
        time.sleep(0.005)


if __name__ == "__main__":
    main(sys.argv[1])
