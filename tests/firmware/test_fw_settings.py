"""BoardSettings: decoded once per accepted write, and a new register is one table row plus one field."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

from emulator.firmware.board import Board
from emulator.firmware.settings import BoardSettings
from emulator.plant import make_plant
from protocol.constants import Mode
from protocol.registers import by_name
from protocol.values import to_raw

ROOT = Path(__file__).resolve().parents[2]


def a(name: str) -> int:
    return by_name(name).address


def test_settings_follow_every_accepted_write_and_no_refused_one() -> None:
    board = Board(0x10)
    assert board.settings.position_target_mm == 100.0 and board.settings.force_dither is False
    assert (
        board.write(
            [(a("POSITION_SETPOINT"), to_raw("POSITION_SETPOINT", 199.0)), (a("FORCE_PWM_DITHER"), 1)]
        )
        is None
    )
    s = board.settings
    assert s.position_setpoint_mm == 199.0 and s.force_dither is True
    assert s.position_target_mm == s.soft_max_mm == 198.0  # clamped to the soft stroke, once, here
    assert board.write([(a("PWM_LIMIT"), 300)]) is not None
    assert board.settings is s and s.pwm_limit == 255
    # the tick reads no register: a register changed behind the settings' back changes nothing
    board.write([(a("MODE"), Mode.OPEN_LOOP)])
    board.regs.set_raw(a("PWM_OPEN_LOOP"), 99)
    board.feed_watchdog()
    board.tick(make_plant("linear"))
    assert board.pwm_applied == 0


def test_every_register_field_names_a_register_of_the_table() -> None:
    from emulator.firmware.settings import _BANKS, _FIELDS

    assert {name for name, *_ in _FIELDS} | {name for name, _ in _BANKS} <= set(BoardSettings.__slots__)
    assert all(by_name(source.name).address == address for _, address, _, _, source in _FIELDS)


def test_a_new_register_is_one_row_and_one_field(tmp_path: Path) -> None:
    """The recipe of emulator/firmware/settings.py, followed in a copy of the packages: a row in
    protocol/register_map.py and a field in settings.py, nothing else; the board then range-checks, stores,
    decodes and reads back the new register."""
    for package in ("protocol", "emulator"):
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
    script = textwrap.dedent(
        """
        from emulator.firmware.board import Board
        from protocol.constants import ErrorCode
        from protocol.messages import ReadRequest, WriteRequest
        board = Board(0x10)
        assert board.settings.toy_gain == 1.5, board.settings.toy_gain
        assert board.write([(0x1E, 101)]) == (ErrorCode.OUT_OF_RANGE, 0x1E)
        board.handle(WriteRequest(0x10, 1, [(0x1E, 40)]))
        assert board.settings.toy_gain == 20.0
        assert board.handle(ReadRequest(0x10, 2, [0x1E])).as_dict() == {0x1E: 40}
        assert Board(0x10, registers={"TOY_GAIN": 8}).settings.toy_gain == 4.0
        print("ok")
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
