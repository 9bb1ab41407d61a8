"""Configuration: the TOML file and the flags, validated into one object; errors name the key or flag."""

from __future__ import annotations

from pathlib import Path

import pytest

from emulator.config import ConfigError, EmulatorConfig, load_config_file, resolve_config


def settings_from(**flags: object) -> dict[str, tuple[object, str]]:
    keys = {
        "tcp": "endpoints.tcp",
        "link": "endpoints.link",
        "pty": "endpoints.pty",
        "baud": "endpoints.baud",
        "listen": "endpoints.listen",
    }
    return {keys.get(k, k): (v, f"--{k}") for k, v in flags.items()}


def test_defaults_are_one_board_at_0x10_nonlinear_real_time_on_a_pty() -> None:
    config = resolve_config({})
    assert config == EmulatorConfig()
    assert config.addresses == (0x10,)
    assert config.pty and config.tcp_port is None
    assert config.speed == 1.0 and not config.lockstep


def test_boards_alone_take_consecutive_addresses_and_speed_max_is_lockstep() -> None:
    config = resolve_config(settings_from(boards="3", speed="max"))
    assert config.addresses == (0x10, 0x11, 0x12)
    assert config.lockstep


def test_a_tcp_port_alone_means_no_pty() -> None:
    config = resolve_config(settings_from(tcp="0"))
    assert config.tcp_port == 0 and not config.pty


def test_file_values_are_read_and_flags_override_them(tmp_path: Path) -> None:
    path = tmp_path / "emu.toml"
    path.write_text(
        'addresses = [0x20, "0x21"]\nplant = "linear"\nseed = 7\nspeed = 10\n'
        '[endpoints]\ntcp = 0\npty = true\nlink = "pneumo0"\nbaud = 115200\nlatency_ms = 16\n'
    )
    settings = load_config_file(path)
    config = resolve_config(settings)
    assert config.addresses == (0x20, 0x21)
    assert config.plant == "linear" and config.seed == 7 and config.speed == 10.0
    assert config.tcp_port == 0 and config.pty and config.link == tmp_path / "pneumo0"
    assert config.baud == 115200 and config.latency_ms == 16.0
    settings.update(settings_from(seed="9", speed="max"))
    overridden = resolve_config(settings)
    assert overridden.seed == 9 and overridden.lockstep and overridden.addresses == (0x20, 0x21)


@pytest.mark.parametrize(
    "flags, named, says",
    [
        ({"addresses": "0x10,0x05"}, "--addresses", "0x05 is not an actuator board address"),
        ({"addresses": "0x10,0x7E"}, "--addresses", "0x7E is not an actuator board address"),
        ({"addresses": "0x10,zz"}, "--addresses", "'zz' is not an address"),
        ({"addresses": "0x10,0x10"}, "--addresses", "repeated address 0x10"),
        ({"boards": "2", "addresses": "0x10"}, "--boards", "2 boards but 1 addresses"),
        ({"boards": "17"}, "--boards", "within 1..16"),
        ({"plant": "quadratic"}, "--plant", "must be one of nonlinear, linear"),
        ({"speed": "0"}, "--speed", "within 0.01..655.35"),
        ({"speed": "fast"}, "--speed", 'speed factor or "max"'),
        ({"tcp": "70000"}, "--tcp", "within 0..65535"),
        ({"baud": "0"}, "--baud", "within 1.."),
        ({"pty": False, "link": "/tmp/x"}, "--link", "needs the pty"),
        ({"seed": "-1"}, "--seed", "within 0.."),
    ],
)
def test_bad_values_are_refused_naming_the_flag(flags: dict[str, object], named: str, says: str) -> None:
    with pytest.raises(ConfigError) as caught:
        resolve_config(settings_from(**flags))
    assert caught.value.key == named
    assert says in str(caught.value)


def test_unknown_file_keys_are_refused_naming_the_key(tmp_path: Path) -> None:
    path = tmp_path / "emu.toml"
    path.write_text("boards = 1\n[endpoints]\ntcp_port = 5\n")
    with pytest.raises(ConfigError, match=r"endpoints\.tcp_port: unknown key"):
        load_config_file(path)
    path.write_text("bords = 1\n")
    with pytest.raises(ConfigError, match="bords: unknown key"):
        load_config_file(path)


def test_bad_file_values_name_the_file_and_key(tmp_path: Path) -> None:
    path = tmp_path / "emu.toml"
    path.write_text("[endpoints]\nlatency_ms = -3\n")
    with pytest.raises(ConfigError) as caught:
        resolve_config(load_config_file(path))
    assert caught.value.key == f"{path}: endpoints.latency_ms"


def test_missing_and_malformed_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_config_file(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("boards = [\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config_file(bad)


def test_plant_params_file_must_match_the_plant_kind(tmp_path: Path) -> None:
    from emulator.plant import LinearParams, save_params

    params_path = tmp_path / "linear.toml"
    save_params(params_path, LinearParams(initial_position_mm=50.0))
    config = resolve_config(settings_from(plant="linear", plant_params=str(params_path)))
    assert config.plant_params == LinearParams(initial_position_mm=50.0)
    with pytest.raises(ConfigError, match="holds linear parameters but the plant is nonlinear"):
        resolve_config(settings_from(plant="nonlinear", plant_params=str(params_path)))


def test_listen_urls_open_by_scheme_and_alone_mean_no_pty(tmp_path: Path) -> None:
    config = resolve_config(settings_from(listen=["rfc2217://127.0.0.1:0"]))
    assert not config.pty and config.endpoint_urls == ("rfc2217://127.0.0.1:0",)
    path = tmp_path / "emu.toml"
    path.write_text('[endpoints]\ntcp = 0\nlink = "p0"\nlisten = ["rfc2217://[::1]:5000"]\n')
    config = resolve_config(load_config_file(path))
    assert config.endpoint_urls == (f"pty://{tmp_path / 'p0'}", "tcp://127.0.0.1:0", "rfc2217://[::1]:5000")


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("serial:///dev/ttyS0", "unknown endpoint scheme 'serial' .known: pty, rfc2217, tcp"),
        ("rfc2217://127.0.0.1", "give a port"),
        ("tcp://127.0.0.1:http", "Port could not be cast"),
        ("127.0.0.1:5000", "not an endpoint URL"),
    ],
)
def test_a_bad_listen_url_is_refused_with_its_reason(url: str, message: str) -> None:
    with pytest.raises(ConfigError, match=rf"--listen: .*{message}"):
        resolve_config(settings_from(listen=[url]))
