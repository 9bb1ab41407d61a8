"""The host build: compiled with the system cc, cached per source hash, a clear error without a compiler."""

from __future__ import annotations

import os
import shutil
import tomllib
from pathlib import Path

import pytest

from emulator.cfirmware import build


def _copy_firmware(tmp_path: Path) -> Path:
    root = tmp_path / "firmware"
    shutil.copytree(build.firmware_dir(), root, ignore=shutil.ignore_patterns("build*"))
    return root


def test_build_is_cached_per_source_hash(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = _copy_firmware(tmp_path)
    monkeypatch.setenv(build.FIRMWARE_ENV, str(root))
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    first = build.build_shared_library()
    assert first.is_file() and first.is_relative_to(tmp_path / "cache")
    stamp = first.stat().st_mtime_ns
    assert build.build_shared_library() == first
    assert first.stat().st_mtime_ns == stamp  # not rebuilt
    source = root / "src" / "pn_codec.c"
    source.write_text(source.read_text() + "\n/* changed */\n")
    second = build.build_shared_library()
    assert second != first and second.is_file()
    assert not [p for p in second.parent.parent.iterdir() if p.name.startswith(".")]  # no temp dir left


def test_default_cache_is_under_xdg_cache_home(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(build.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert build.cache_root() == tmp_path / "pneumo-hil"


def test_missing_compiler_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CC", "no-such-cc-pneumo")
    with pytest.raises(build.CompilerMissing, match="apt-get install gcc"):
        build.build_shared_library()


def test_a_compile_error_names_the_compiler_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = _copy_firmware(tmp_path)
    (root / "src" / "broken.c").write_text("int broken(void) { return 1 }\n")
    monkeypatch.setenv(build.FIRMWARE_ENV, str(root))
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    with pytest.raises(build.BuildFailed, match=r"broken\.c"):
        build.build_shared_library()
    assert os.listdir(tmp_path / "cache" / "host") == []


def test_every_firmware_source_ships_with_the_package() -> None:
    """An installed copy compiles the same sources: pyproject's package data for emulator.cfirmware (read
    through the package's link to firmware/) names every .c, .h, linker script and target Makefile a build
    may use."""
    root = Path(__file__).resolve().parents[2]
    config = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = config["tool"]["setuptools"]["package-data"]["emulator.cfirmware"]
    package = root / "emulator" / "cfirmware"
    shipped = {p.resolve() for pattern in patterns for p in package.glob(pattern)}
    sources = {
        p.resolve()
        for p in (root / "firmware").rglob("*")
        if (p.suffix in (".c", ".h", ".ld") or p.name == "Makefile") and "build" not in p.parts
    }
    assert sources and shipped == sources
    assert build.firmware_dir() == build.SOURCES and (build.SOURCES / "src" / "pn_board.c").is_file()
