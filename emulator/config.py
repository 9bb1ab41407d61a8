"""The emulator's configuration: a TOML file and/or the command line, validated once into one object.

A configuration file (``--config FILE``) looks like this; every key is optional, and a command-line flag
given explicitly overrides the file's value::

    boards = 2                      # actuator boards on the bus (1..16)
    addresses = [0x10, 0x11]        # their 7-bit I2C addresses (0x08..0x77; "0x10" strings work too)
    plant = "nonlinear"             # or "linear" (the paper's eq 6 and 7)
    plant_params = "plant.toml"     # parameter file (emulator.plant.load_params); relative paths here
                                    # (plant_params, link, nv_store) are relative to this file's folder
    seed = 0                        # sensor noise and link-fault seed
    speed = 1.0                     # device time: 1 real time, X accelerated, "max" lockstep
    realtime_priority = true        # SCHED_FIFO for the clock thread in real time (if permitted)
    firmware = "python"             # or "c": the C99 firmware (firmware/) on the bridge and every board,
                                    # or "avr": the C bridge and the boards' ATmega328P image in simavr;
                                    # default $PNEUMO_EMULATOR_FIRMWARE, else "python"
    plant_impl = "python"           # or "c": the physical plant integrated in C (emulator/cplant), the
                                    # same results; default $PNEUMO_EMULATOR_PLANT_IMPL, else "python"
    nv_store = "boards.nv.json"     # the boards' non-volatile stores in this file (emulator/nvfile.py);
                                    # absent: in memory, each board commissioned for its plant

    [endpoints]
    pty = true                      # a pseudo-terminal (default when no TCP port is given, or a link is)
    link = "/tmp/pneumo0"           # stable symlink to the pty slave (removed on exit)
    tcp = 5555                      # TCP port (0 = pick a free one); absent = no TCP endpoint
    host = "127.0.0.1"              # TCP bind address
    baud = 115200                   # pace bytes at this baud rate, 8N1 (absent = unpaced)
    latency_ms = 16.0               # added one-way latency, like an FTDI adapter's latency timer
    listen = ["rfc2217://127.0.0.1:0"]  # more endpoints, by URL (emulator/endpoints/registry.py)

Every error names the key (or the flag) and the value that is wrong: :class:`ConfigError`.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from emulator import FIRMWARE_ENV, PLANT_IMPL_ENV  # a program starting emulators (the bench) sets them there
from emulator.assembly import FIRMWARES
from emulator.bus.numbering import MAX_BOARD_COUNT
from emulator.cplant import DEFAULT_PLANT_IMPL, PLANT_IMPLS, check_plant_impl
from emulator.endpoints.errors import EndpointError
from emulator.endpoints.registry import check_url
from emulator.endpoints.tcp import TCP_DEFAULT_HOST
from emulator.nvfile import NvFileError, NvStoreFile
from emulator.plant import InvalidParameterError, load_params
from emulator.plant.factory import KINDS as PLANT_KINDS
from emulator.plant.params import params_from_mapping
from protocol.constants import ACTUATOR_ADDRESS_MAX, ACTUATOR_ADDRESS_MIN, DEFAULT_ACTUATOR_ADDRESS

DEFAULT_SPEED_FACTOR: float = 1.0
"""Device time runs at wall-clock speed unless told otherwise."""

DEFAULT_BOARD_COUNT: int = 1
"""Actuator boards on the emulated bus when the command line does not say."""

SPEED_MAX = "max"
"""The ``speed`` value that selects lockstep device time (as fast as the host grants credit)."""
SPEED_FACTOR_MIN = 0.01
"""Slowest accelerated speed (SPEED_X100 = 1)."""
SPEED_FACTOR_MAX = 655.35
"""Fastest accelerated speed (SPEED_X100 = 65535)."""
TCP_PORT_MAX = 65535
BAUD_MAX = 100_000_000
LATENCY_MS_MAX = 10_000.0

TOP_LEVEL_KEYS = (
    "boards", "addresses", "plant", "plant_params", "seed", "speed", "realtime_priority", "firmware",
    "nv_store", "tick_stamps", "plant_impl",
)  # fmt: skip
ENDPOINT_KEYS = ("pty", "link", "tcp", "host", "baud", "latency_ms", "listen")


class ConfigError(ValueError):
    """A configuration value is invalid; ``key`` names it (a file key or a command-line flag)."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Everything the emulator needs to start, validated."""

    addresses: tuple[int, ...] = (DEFAULT_ACTUATOR_ADDRESS,)
    plant: str = "nonlinear"
    plant_params: Any = None
    """A loaded parameter set of the plant's kind, or None for the calibrated default."""
    seed: int = 0
    speed: float | None = DEFAULT_SPEED_FACTOR
    """Speed factor (1.0 real time, other values accelerated), or None for lockstep ("max")."""
    realtime_priority: bool = True
    """Run the device clock's thread SCHED_FIFO while in real time (devicetime/priority.py)."""
    firmware: str = "python"
    """What runs on the bridge and every board: "python" (emulator/firmware), "c" (firmware/, built for the
    host), or "avr" (the C bridge and the boards' ATmega328P image in simavr)."""
    plant_impl: str = DEFAULT_PLANT_IMPL
    """What integrates the physical plant: "python" (emulator/plant, the reference) or "c" (emulator/cplant,
    built for the host); the linear plant is Python either way."""
    nv_store: Any = None
    """The boards' non-volatile stores in a file (an :class:`emulator.nvfile.NvStoreFile`, read and checked
    here), or None: in memory, each board commissioned for its plant."""
    pty: bool = True
    link: Path | None = None
    tcp_port: int | None = None
    tcp_host: str = TCP_DEFAULT_HOST
    baud: int | None = None
    latency_ms: float = 0.0
    listen: tuple[str, ...] = ()
    """Endpoint URLs beyond the pty and TCP shorthands (``rfc2217://127.0.0.1:0`` ...)."""

    @property
    def endpoint_urls(self) -> tuple[str, ...]:
        """Every endpoint to open, as URLs of emulator/endpoints/registry.py: the pty, TCP, then listen."""
        urls = []
        if self.pty:
            urls.append("pty://" + ("" if self.link is None else str(self.link)))
        if self.tcp_port is not None:
            host = f"[{self.tcp_host}]" if ":" in self.tcp_host else self.tcp_host
            urls.append(f"tcp://{host}:{self.tcp_port}")
        return (*urls, *self.listen)

    tick_stamps: Path | None = None
    """Benchmarks: where each tick's wall time is appended (emulator/devicetime/stamps.py); None: off."""

    @property
    def boards(self) -> int:
        """Number of actuator boards."""
        return len(self.addresses)

    @property
    def lockstep(self) -> bool:
        """True when device time advances only on host-granted credit."""
        return self.speed is None


Labelled = dict[str, tuple[Any, str]]
"""Flat settings: key ("boards", "endpoints.tcp") -> (value, label naming where it came from)."""


def load_config_file(path: str | Path) -> Labelled:
    """Read a TOML configuration file into labelled settings (unknown keys are refused)."""
    file_path = Path(path)
    try:
        with file_path.open("rb") as stream:
            data = tomllib.load(stream)
    except FileNotFoundError as error:
        raise ConfigError("--config", f"no such file: {file_path}") from error
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{file_path}", f"not valid TOML: {error}") from error
    except OSError as error:
        raise ConfigError("--config", f"cannot read {file_path}: {error.strerror}") from error
    return flatten_file_mapping(data, file_path)


def flatten_file_mapping(data: Mapping[str, Any], file_path: Path) -> Labelled:
    """Labelled settings from a parsed configuration mapping; relative paths resolve against the file."""
    settings: Labelled = {}
    for key, value in data.items():
        if key == "endpoints":
            if not isinstance(value, Mapping):
                raise ConfigError(f"{file_path}: endpoints", "must be a table ([endpoints])")
            for sub_key, sub_value in value.items():
                if sub_key not in ENDPOINT_KEYS:
                    raise ConfigError(
                        f"{file_path}: endpoints.{sub_key}",
                        f"unknown key (known: {', '.join(ENDPOINT_KEYS)})",
                    )
                settings[f"endpoints.{sub_key}"] = (sub_value, f"{file_path}: endpoints.{sub_key}")
        elif key in TOP_LEVEL_KEYS:
            settings[key] = (value, f"{file_path}: {key}")
        else:
            raise ConfigError(
                f"{file_path}: {key}", f"unknown key (known: {', '.join((*TOP_LEVEL_KEYS, 'endpoints'))})"
            )
    for key in ("plant_params", "endpoints.link", "nv_store"):
        if key in settings and isinstance(settings[key][0], str):
            value, label = settings[key]
            settings[key] = (str(file_path.parent / value), label)
    return settings


def resolve_config(settings: Labelled) -> EmulatorConfig:
    """Validate labelled settings (file values overlaid by command-line values) into a config."""
    unknown = set(settings) - set(TOP_LEVEL_KEYS) - {f"endpoints.{k}" for k in ENDPOINT_KEYS}
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(settings[key][1], "unknown setting")
    addresses = _addresses(settings)
    plant = _plant(settings)
    params = _plant_params(settings, plant)
    tcp_port = _optional_int(settings, "endpoints.tcp", 0, TCP_PORT_MAX)
    pty_setting = settings.get("endpoints.pty")
    link = _optional_path(settings, "endpoints.link")
    listen = _listen(settings)
    default_pty = (tcp_port is None and not listen) or link is not None
    pty = default_pty if pty_setting is None else _bool(*pty_setting)
    if link is not None and not pty:
        raise ConfigError(settings["endpoints.link"][1], "a symlink needs the pty endpoint (--pty)")
    if not pty and tcp_port is None and not listen:
        raise ConfigError(settings["endpoints.pty"][1], "no endpoint left: enable the pty or give a TCP port")
    host_value, host_label = settings.get("endpoints.host", (TCP_DEFAULT_HOST, "endpoints.host"))
    if not isinstance(host_value, str) or not host_value:
        raise ConfigError(host_label, f"must be a host name or address, got {host_value!r}")
    latency_value, latency_label = settings.get("endpoints.latency_ms", (0.0, "endpoints.latency_ms"))
    latency_ms = _number(latency_value, latency_label, 0.0, LATENCY_MS_MAX)
    seed_value, seed_label = settings.get("seed", (0, "seed"))
    stamps = _optional_path(settings, "tick_stamps")
    if stamps is not None and not stamps.parent.is_dir():
        raise ConfigError(settings["tick_stamps"][1], f"no folder {stamps.parent} to write {stamps.name} in")
    return EmulatorConfig(
        addresses=addresses,
        plant=plant,
        plant_params=params,
        seed=_int(seed_value, seed_label, 0, 2**63 - 1),
        speed=_speed(settings),
        realtime_priority=_bool(*settings.get("realtime_priority", (True, "realtime_priority"))),
        firmware=_firmware(settings),
        plant_impl=_plant_impl(settings, plant, params),
        nv_store=_nv_store(settings),
        pty=pty,
        link=link,
        tcp_port=tcp_port,
        tcp_host=host_value,
        baud=_optional_int(settings, "endpoints.baud", 1, BAUD_MAX),
        latency_ms=latency_ms,
        listen=listen,
        tick_stamps=stamps,
    )


# ---------------------------------------------------------------------------------------------------------
# one validator per setting
# ---------------------------------------------------------------------------------------------------------
def parse_address(text: Any, label: str) -> int:
    """A 7-bit actuator address from an int or a string ("0x10", "16")."""
    if isinstance(text, bool):
        raise ConfigError(label, f"{text!r} is not an address")
    if isinstance(text, str):
        try:
            value = int(text.strip(), 0)
        except ValueError as error:
            raise ConfigError(label, f"{text!r} is not an address (write e.g. 0x10)") from error
    elif isinstance(text, int):
        value = text
    else:
        raise ConfigError(label, f"{text!r} is not an address (write e.g. 0x10)")
    if not ACTUATOR_ADDRESS_MIN <= value <= ACTUATOR_ADDRESS_MAX:
        raise ConfigError(
            label,
            f"0x{value:02X} is not an actuator board address "
            f"(0x{ACTUATOR_ADDRESS_MIN:02X}..0x{ACTUATOR_ADDRESS_MAX:02X})",
        )
    return value


def _addresses(settings: Labelled) -> tuple[int, ...]:
    boards_setting = settings.get("boards")
    boards = None if boards_setting is None else _int(*boards_setting, 1, MAX_BOARD_COUNT)
    address_setting = settings.get("addresses")
    if address_setting is None:
        count = DEFAULT_BOARD_COUNT if boards is None else boards
        return tuple(DEFAULT_ACTUATOR_ADDRESS + i for i in range(count))
    raw, label = address_setting
    items = [part for part in raw.split(",") if part.strip()] if isinstance(raw, str) else raw
    if not isinstance(items, list | tuple) or not items:
        raise ConfigError(label, f"must be a non-empty list of addresses, got {raw!r}")
    addresses = tuple(parse_address(item, label) for item in items)
    if len(addresses) > MAX_BOARD_COUNT:
        raise ConfigError(
            label, f"{len(addresses)} addresses: the bus holds at most {MAX_BOARD_COUNT} boards"
        )
    repeated = sorted({a for a in addresses if addresses.count(a) > 1})
    if repeated:
        raise ConfigError(label, "repeated address " + ", ".join(f"0x{a:02X}" for a in repeated))
    if boards is not None and boards != len(addresses):
        assert boards_setting is not None
        raise ConfigError(
            boards_setting[1], f"{boards} boards but {len(addresses)} addresses given ({label})"
        )
    return addresses


def _plant(settings: Labelled) -> str:
    value, label = settings.get("plant", ("nonlinear", "plant"))
    if value not in PLANT_KINDS:
        raise ConfigError(label, f"must be one of {', '.join(PLANT_KINDS)}, got {value!r}")
    return str(value)


def _plant_params(settings: Labelled, plant: str) -> Any:
    setting = settings.get("plant_params")
    if setting is None:
        return None
    value, label = setting
    if not isinstance(value, str | Path):
        raise ConfigError(label, f"must be a file path, got {value!r}")
    path = Path(value)

    try:
        params = load_params(path)
    except FileNotFoundError as error:
        raise ConfigError(label, f"no such file: {path}") from error
    except UnicodeDecodeError as error:
        raise ConfigError(label, f"{path}: not a text file ({error.reason})") from error
    except (InvalidParameterError, ValueError, OSError) as error:
        raise ConfigError(label, f"{path}: {error}") from error
    _check_kind(params, plant, label, str(path))
    return params


def _check_kind(params: Any, plant: str, label: str, source: str) -> None:
    if getattr(params, "KIND", None) != plant:
        kind = getattr(params, "KIND", "?")
        raise ConfigError(label, f"{source} holds {kind} parameters but the plant is {plant}")


def check_plant_mapping(plant: str, overrides: Mapping[str, Any], label: str) -> Any:
    """The parameter set a plant of kind ``plant`` gets from ``overrides`` (sections of a parameter file,
    without ``kind``), validated exactly as a ``--plant-params`` file: ConfigError naming ``label`` and the
    parameter. What the bench checks a campaign's ``plant_params`` with before anything moves."""

    if plant not in PLANT_KINDS:
        raise ConfigError(label, f"plant must be one of {', '.join(PLANT_KINDS)}, got {plant!r}")
    data = {key: value for key, value in overrides.items() if key != "kind"}
    given = overrides.get("kind", plant)
    try:
        params = params_from_mapping({"kind": given, **data})
    except (InvalidParameterError, ValueError, TypeError) as error:
        raise ConfigError(label, str(error)) from error
    _check_kind(params, plant, label, "the parameters")
    return params


def default_plant_params(plant: str) -> Any:
    """The calibrated default parameter set of a plant kind (what a template file starts from)."""
    return check_plant_mapping(plant, {}, "plant")


def _firmware(settings: Labelled) -> str:
    default = os.environ.get(FIRMWARE_ENV) or "python"
    value, label = settings.get("firmware", (default, f"${FIRMWARE_ENV}"))
    if value not in FIRMWARES:
        raise ConfigError(label, f"must be one of {', '.join(FIRMWARES)}, got {value!r}")
    return str(value)


def _plant_impl(settings: Labelled, plant: str, params: Any) -> str:
    default = os.environ.get(PLANT_IMPL_ENV) or DEFAULT_PLANT_IMPL
    value, label = settings.get("plant_impl", (default, f"${PLANT_IMPL_ENV}"))
    if value not in PLANT_IMPLS:
        raise ConfigError(label, f"must be one of {', '.join(PLANT_IMPLS)}, got {value!r}")
    try:
        check_plant_impl(str(value), plant, params)
    except ValueError as error:
        raise ConfigError(label, str(error)) from None
    return str(value)


def _nv_store(settings: Labelled) -> Any:
    path = _optional_path(settings, "nv_store")
    if path is None:
        return None

    try:
        return NvStoreFile(path)
    except NvFileError as error:
        raise ConfigError(settings["nv_store"][1], str(error)) from None


def _speed(settings: Labelled) -> float | None:
    value, label = settings.get("speed", (DEFAULT_SPEED_FACTOR, "speed"))
    if isinstance(value, str):
        if value.strip().lower() == SPEED_MAX:
            return None
        try:
            value = float(value)
        except ValueError as error:
            raise ConfigError(label, f'must be a speed factor or "max", got {value!r}') from error
    return _number(value, label, SPEED_FACTOR_MIN, SPEED_FACTOR_MAX)


def _optional_int(settings: Labelled, key: str, low: int, high: int) -> int | None:
    setting = settings.get(key)
    if setting is None or setting[0] is None:
        return None
    return _int(*setting, low, high)


def _listen(settings: Labelled) -> tuple[str, ...]:
    """``endpoints.listen``: endpoint URLs of a registered scheme (``--listen`` may be repeated)."""
    if "endpoints.listen" not in settings:
        return ()
    value, label = settings["endpoints.listen"]
    urls = [value] if isinstance(value, str) else value
    if not isinstance(urls, list | tuple) or not all(isinstance(url, str) for url in urls):
        raise ConfigError(label, f"must be a list of endpoint URLs, got {value!r}")
    for url in urls:
        try:
            check_url(url)
        except EndpointError as error:
            raise ConfigError(label, str(error)) from error
    return tuple(urls)


def _optional_path(settings: Labelled, key: str) -> Path | None:
    setting = settings.get(key)
    if setting is None or setting[0] is None:
        return None
    value, label = setting
    if not isinstance(value, str | Path) or not str(value):
        raise ConfigError(label, f"must be a file path, got {value!r}")
    return Path(value)


def _int(value: Any, label: str, low: int, high: int) -> int:
    if isinstance(value, str):
        try:
            value = int(value.strip(), 0)
        except ValueError as error:
            raise ConfigError(label, f"must be an integer, got {value!r}") from error
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(label, f"must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(label, f"must be within {low}..{high}, got {value}")
    return value


def _number(value: Any, label: str, low: float, high: float) -> float:
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError as error:
            raise ConfigError(label, f"must be a number, got {value!r}") from error
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(label, f"must be a number, got {value!r}")
    number = float(value)
    if math.isnan(number) or not low <= number <= high:
        raise ConfigError(label, f"must be within {low:g}..{high:g}, got {value!r}")
    return number


def _bool(value: Any, label: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(label, f"must be true or false, got {value!r}")
    return value
