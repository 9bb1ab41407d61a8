"""docs/architecture.md, "Add a register": one row in protocol/register_map.py and one field in
emulator/firmware/settings.py of a copy of the packages; the copy's emulator, started as a process on a
pty, then serves the register and the copy's bench reads and writes it by name over that pty, range
checked by the table, with no other edit."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CLIENT = textwrap.dedent(
    """
    import asyncio, json, subprocess, sys
    from bench.client import BoardClient
    from bench.errors import InvalidRegisterValue
    from bench.launcher import emulator_argv

    async def main(port):
        async with await BoardClient.connect(port) as client:
            assert (await client.read(0x10, ["TOY_GAIN"]))["TOY_GAIN"] == 1.5
            await client.write(0x10, {"TOY_GAIN": 20.0})
            assert (await client.read_raw(0x10, ["TOY_GAIN"]))["TOY_GAIN"] == 40
            try:
                await client.write(0x10, {"TOY_GAIN": 50.5})
            except InvalidRegisterValue as exc:
                assert "TOY_GAIN" in str(exc), exc
            else:
                raise AssertionError("an out-of-range value was not refused")
            assert (await client.read(0x10, ["TOY_GAIN"]))["TOY_GAIN"] == 20.0

    process = subprocess.Popen(
        emulator_argv(plant="linear", boards=1, seed=0, speed="max"), stdout=subprocess.PIPE, text=True
    )
    try:
        asyncio.run(main(json.loads(process.stdout.readline())["pty"]))
    finally:
        process.terminate()
        process.wait(timeout=10)
    print("ok")
    """
)


def test_a_new_register_is_served_over_a_pty_after_one_row_and_one_field(tmp_path: Path) -> None:
    for package in ("protocol", "emulator", "bench"):
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    table = tmp_path / "protocol" / "register_map.py"
    anchor = '    Register("FORCE_PWM_DITHER",'
    text = table.read_text()
    assert text.count(anchor) == 1
    row = '    Register("TOY_GAIN", 0x1E, _A, U16, 0.5, "x", 0, 100, RW, 3, "A toy register."),\n'
    table.write_text(text.replace(anchor, row + anchor))
    settings = tmp_path / "emulator" / "firmware" / "settings.py"
    anchor = '    force_dither: Annotated[bool, flag("FORCE_PWM_DITHER")]\n'
    text = settings.read_text()
    assert text.count(anchor) == 1
    settings.write_text(text.replace(anchor, anchor + '    toy_gain: Annotated[float, scaled("TOY_GAIN")]\n'))
    done = subprocess.run(
        [sys.executable, "-c", CLIENT],
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-3000:]
