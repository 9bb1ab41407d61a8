"""The flashable images: ``make -C firmware/targets/<target>`` builds them as a lab would, and they fit
their chips; the budgets' own figures (16 KB / 1 KB, cycles, answer times) are measured by
benchmarks/bench_firmware.py."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from emulator.cfirmware import targets
from emulator.cfirmware.build import firmware_dir

REPO = Path(__file__).resolve().parents[2]


def _hex_bytes(path: Path) -> int:
    """Data bytes of an Intel HEX file (its records checked)."""
    total = 0
    for line in path.read_text().split():
        assert line.startswith(":"), line
        record = bytes.fromhex(line[1:])
        assert sum(record) & 0xFF == 0, f"bad checksum: {line}"
        if record[3] == 0:
            total += record[0]
    return total


@pytest.mark.parametrize("target", ["avr", "m0"])
def test_make_builds_each_flashable_image(target: str, tmp_path: Path) -> None:
    result = subprocess.run(
        ["make", "-C", str(REPO / "firmware" / "targets" / target), f"OUT={tmp_path}"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    for image in ("actuator", "bridge"):
        elf = tmp_path / f"{image}.elf"
        assert elf.is_file()
        measured = targets.build_image(target, image)
        if target == "avr":  # the .hex a programmer takes holds exactly the image's flash
            assert _hex_bytes(tmp_path / f"{image}.hex") == measured.flash_bytes
        else:
            assert (tmp_path / f"{image}.bin").stat().st_size == measured.flash_bytes
    assert image in result.stdout  # make prints the sizes


def test_the_avr_actuator_fits_an_atmega328p_with_its_interrupts() -> None:
    image = targets.build_image("avr", targets.ACTUATOR)
    assert image.flash_bytes <= targets.AVR_FLASH_LIMIT
    assert image.ram_bytes <= targets.AVR_RAM_LIMIT
    assert image.stack.path[:2] == ("main", "pn_actuator_service")
    assert image.stack.interrupt and image.stack.interrupt[0].startswith("__vector_")
    handlers = {name for name in image.symbols if name.startswith("__vector_")}
    assert {"__vector_1", "__vector_2", "__vector_11", "__vector_24"} <= handlers  # INT0, INT1, TIMER1, TWI


def test_the_avr_bridge_fits_an_atmega328p_at_four_boards() -> None:
    image = targets.build_image("avr", targets.BRIDGE, bridge_boards=4)
    assert image.flash_bytes <= targets.AVR_FLASH_LIMIT
    assert image.ram_bytes <= targets.AVR_RAM_LIMIT
    bigger = targets.build_image("avr", targets.BRIDGE, bridge_boards=8)
    assert bigger.static_ram_bytes > image.static_ram_bytes  # the board count sizes what it keeps


def test_the_m0_images_fit_the_stm32g031() -> None:
    for image in (targets.ACTUATOR, targets.BRIDGE):
        measured = targets.build_image("m0", image)
        assert measured.flash_bytes <= targets.M0_FLASH_LIMIT
        assert measured.ram_bytes <= targets.M0_RAM_LIMIT
        assert measured.stack.path[:2] == ("pn_reset_handler", "main")


def test_the_core_never_includes_a_target() -> None:
    # the core reaches hardware only through pn_hal.h (pn_port.h names the compilers' flash tables)
    root = firmware_dir()
    targets = root / "targets"
    # a target's build/ holds the generated headers a `make` wrote there, not the target's own
    own = [p for p in targets.rglob("*.h") if "build" not in p.relative_to(targets).parts]
    target_headers = [p.name for p in own] + ["avr/io.h", "avr/interrupt.h"]
    for folder in ("src", "include", "app"):
        for source in (root / folder).glob("*.[ch]"):
            text = source.read_text()
            for header in target_headers:
                assert f"{header}>" not in text and f'{header}"' not in text, (source, header)
    assert "pn_board.h" not in (root / "include" / "pn_hal.h").read_text()


def test_the_host_target_builds_the_emulator_s_library(tmp_path: Path) -> None:
    result = subprocess.run(
        ["make", "-C", str(REPO / "firmware" / "targets" / "host"), f"OUT={tmp_path}"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    library = tmp_path / "libpneumo_fw.so"
    symbols = subprocess.run(["nm", "-D", str(library)], capture_output=True, text=True, check=True).stdout
    for name in (
        "fw_tick",
        "pn_bridge_service",
        "pn_actuator_service",
        "hal_nv_write",
        "pn_host_hal_connect",
    ):
        assert f" T {name}" in symbols, name


def test_the_flash_commands_call_avrdude_on_the_image(tmp_path: Path) -> None:
    # no board here: make's dry run prints what `make flash-actuator PORT=...` would run
    for image in ("actuator", "bridge"):
        result = subprocess.run(
            [
                "make",
                "-n",
                "-C",
                str(REPO / "firmware" / "targets" / "avr"),
                f"flash-{image}",
                "PORT=/dev/ttyACM1",
                f"OUT={tmp_path}",
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        assert result.returncode == 0, result.stderr
        expected = (
            f"avrdude -p m328p -c arduino -P /dev/ttyACM1 -b 115200 -U flash:w:{tmp_path}/{image}.hex:i"
        )
        assert expected in result.stdout
