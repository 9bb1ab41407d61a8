"""``pneumo-emulator --plant-impl c``: the physical plant integrated in C, as a user starts it (a real
subprocess on a real pty), gives the Python plant's telemetry; a bad choice exits 2 naming the flag."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from emu_host import HostClient

from emulator.cli import EXIT_USAGE, main
from protocol.constants import Mode
from protocol.messages import Telemetry

BOARD = 0x10
TICKS = 400
GRANT_CHUNK = 50


def closed_loop_script(host: HostClient) -> list[Telemetry]:
    """Position steps under the board's own controller, then open loop, telemetry every tick (lockstep)."""
    host.write_ok(BOARD, WATCHDOG_MS=0)
    host.sync_write(20, [(BOARD, "POSITION_SETPOINT", 14_000), (BOARD, "MODE", Mode.POSITION)])
    host.sync_write(180, [(BOARD, "POSITION_SETPOINT", 7_000)])
    host.sync_write(320, [(BOARD, "MODE", Mode.OPEN_LOOP), (BOARD, "PWM_OPEN_LOOP", 90)])
    host.stream(1, [BOARD])
    # granted a chunk at a time, as the bench does: 400 ticks at once outrun a loaded reader, and the
    # emulator drops what the full pty cannot take (TELEMETRY_DROPPED), so the frames would never all come
    for granted in range(GRANT_CHUNK, TICKS + 1, GRANT_CHUNK):
        host.grant(GRANT_CHUNK)
        frames = host.wait_telemetry(granted, timeout_s=60.0)
    return [frame for frame in frames if frame.tick < TICKS]


def test_the_c_plant_gives_the_python_plants_telemetry(emulator_process_factory: Any) -> None:
    runs: dict[str, list[Telemetry]] = {}
    for impl in ("python", "c"):
        emu = emulator_process_factory("--plant-impl", impl, "--speed", "max", "--seed", "4")
        assert emu.info["plant_impl"] == impl
        with HostClient(emu.info["pty"]) as host:
            runs[impl] = closed_loop_script(host)
        code, stderr = emu.terminate()
        assert code == 0, stderr
        assert f"integrated in {'C' if impl == 'c' else 'Python'}" in stderr
    python, c = runs["python"], runs["c"]
    assert [frame.tick for frame in c] == list(range(TICKS))
    positions = [frame.samples[0].position_counts for frame in c]
    assert max(positions) > 13_000 and min(positions[250:320]) < 8_000  # the steps really ran
    agree = sum(
        abs(a.samples[0].position_counts - b.samples[0].position_counts) <= 1
        and abs(a.samples[0].force_count - b.samples[0].force_count) <= 1
        for a, b in zip(python, c, strict=True)
    )
    assert agree / TICKS >= 0.999


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--plant-impl", "fortran"], "--plant-impl: must be one of python, c, got 'fortran'"),
    ],
)
def test_a_bad_plant_impl_exits_2_naming_the_flag(argv: list[str], says: str, capsys: Any) -> None:
    assert main(argv) == EXIT_USAGE
    assert says in capsys.readouterr().err


def test_a_config_file_chooses_the_plant_impl(tmp_path: Path, capsys: Any) -> None:
    config = tmp_path / "emu.toml"
    config.write_text('plant_impl = "assembler"\n')
    assert main(["--config", str(config)]) == EXIT_USAGE
    assert f"{config}: plant_impl: must be one of python, c" in capsys.readouterr().err
