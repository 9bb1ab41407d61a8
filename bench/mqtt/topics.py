"""The versioned MQTT topic tree ``pneumo/v1/<bench-id>/...`` (documented in docs/mqtt.md).

Bench level (one bench = one host with its boards)::

    pneumo/v1/<bench>/availability            "online" / "offline" (retained; "offline" is the last will)
    pneumo/v1/<bench>/stats                   publisher counters, JSON (retained)
    pneumo/v1/<bench>/events                  campaign and experiment events, JSON
    pneumo/v1/<bench>/descriptor              the telemetry samples' fields, units and types, JSON (retained)

Board level, ``<board>`` is the board's I2C address as ``0x`` and two lower-case hex digits (``0x10``)::

    pneumo/v1/<bench>/<board>/meta            identity and registers at start, JSON (retained)
    pneumo/v1/<bench>/<board>/state           mode, setpoint, faults, whether commands are enabled (retained)
    pneumo/v1/<bench>/<board>/telemetry       batches of samples, JSON
    pneumo/v1/<bench>/<board>/cmd/<command>   commands in (setpoint, ks, mode, stop)
    pneumo/v1/<bench>/<board>/reply/<command> the answer to each command, JSON

Bench-level names are words and board levels are hex addresses, so the two never collide.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

QOS_TELEMETRY: int = 0
"""Telemetry is a view at 100 Hz: at most once; gaps show in the sequence numbers."""

QOS_CONTROL: int = 1
"""Availability, metadata, state, events, command replies: at least once."""

TOPIC_ROOT: str = "pneumo"
"""First level of every topic."""

TOPIC_VERSION: str = "v1"
"""Second level: the version of the topic tree and its JSON payloads. Bumped on an incompatible change."""

DEFAULT_BENCH_ID: str = "bench0"
"""Bench id used when the user gives none."""

MAX_BENCH_ID_LEN: int = 64
"""Longest bench id accepted (it is one topic level; keep topics short for small dashboards)."""

AVAILABILITY_ONLINE: str = "online"
AVAILABILITY_OFFLINE: str = "offline"
"""Payloads of the availability topic (plain text, retained; ``offline`` is also the last will)."""

MAX_I2C_ADDRESS: int = 0x7F
"""Board addresses in topics are 7-bit I2C addresses; which are actuator boards is the protocol's business."""

AVAILABILITY = "availability"
STATS = "stats"
EVENTS = "events"
DESCRIPTOR = "descriptor"
META = "meta"
STATE = "state"
TELEMETRY = "telemetry"
CMD = "cmd"
REPLY = "reply"

_SINGLE_LEVEL = "+"
_MULTI_LEVEL = "#"
_FORBIDDEN_IN_LEVEL = frozenset("/+#\x00")
_BOARD_LEVEL = re.compile(r"0x[0-9a-f]{2}")


class TopicError(ValueError):
    """A bench id, board address or topic that does not fit the tree; the message names what is wrong."""


def validate_bench_id(bench_id: str) -> str:
    """Return ``bench_id`` if it can be one topic level: non-empty, at most :data:`MAX_BENCH_ID_LEN`
    characters, no ``/``, ``+``, ``#`` or NUL, no leading ``$`` (reserved by brokers), printable."""
    if not isinstance(bench_id, str) or not bench_id:
        raise TopicError("bench id must be a non-empty string")
    if len(bench_id) > MAX_BENCH_ID_LEN:
        raise TopicError(
            f"bench id {bench_id[:16]!r}... is {len(bench_id)} characters; at most {MAX_BENCH_ID_LEN}"
        )
    bad = sorted(set(bench_id) & _FORBIDDEN_IN_LEVEL)
    if bad:
        raise TopicError(
            f"bench id {bench_id!r} contains {', '.join(repr(c) for c in bad)}, not allowed in a topic level"
        )
    if bench_id.startswith("$"):
        raise TopicError(f"bench id {bench_id!r} starts with '$', which brokers reserve for system topics")
    if not bench_id.isprintable() or bench_id != bench_id.strip():
        raise TopicError(f"bench id {bench_id!r} has non-printable characters or surrounding spaces")
    return bench_id


def format_board(address: int) -> str:
    """The topic level of a board address: ``0x10`` for 16."""
    if isinstance(address, bool) or not isinstance(address, int) or not 0 <= address <= MAX_I2C_ADDRESS:
        raise TopicError(f"board address {address!r} is not a 7-bit I2C address (0x00..0x7f)")
    return f"0x{address:02x}"


def parse_board(level: str) -> int:
    """The board address of a topic level (the inverse of :func:`format_board`; only its exact form)."""
    if not _BOARD_LEVEL.fullmatch(level):
        raise TopicError(f"topic level {level!r} is not a board address like '0x10'")
    address = int(level, 16)
    if address > MAX_I2C_ADDRESS:
        raise TopicError(f"board address {level} is not a 7-bit I2C address (0x00..0x7f)")
    return address


@dataclass(frozen=True, slots=True)
class Topics:
    """Every topic of one bench. Build it once (``Topics("lab-a")``); the id is validated here."""

    bench_id: str

    def __post_init__(self) -> None:
        validate_bench_id(self.bench_id)

    @property
    def base(self) -> str:
        return f"{TOPIC_ROOT}/{TOPIC_VERSION}/{self.bench_id}"

    @property
    def availability(self) -> str:
        return f"{self.base}/{AVAILABILITY}"

    @property
    def stats(self) -> str:
        return f"{self.base}/{STATS}"

    @property
    def events(self) -> str:
        return f"{self.base}/{EVENTS}"

    @property
    def descriptor(self) -> str:
        return f"{self.base}/{DESCRIPTOR}"

    def board(self, address: int) -> str:
        return f"{self.base}/{format_board(address)}"

    def meta(self, address: int) -> str:
        return f"{self.board(address)}/{META}"

    def state(self, address: int) -> str:
        return f"{self.board(address)}/{STATE}"

    def telemetry(self, address: int) -> str:
        return f"{self.board(address)}/{TELEMETRY}"

    def command(self, address: int, command: str) -> str:
        return f"{self.board(address)}/{CMD}/{_command_level(command)}"

    def reply(self, address: int, command: str) -> str:
        return f"{self.board(address)}/{REPLY}/{_command_level(command)}"

    @property
    def all_commands_filter(self) -> str:
        """Subscription filter for the commands of every board of this bench (``.../+/cmd/+``). The bridge
        subscribes to all of them so a command to a board without commands enabled gets an answer."""
        return f"{self.base}/{_SINGLE_LEVEL}/{CMD}/{_SINGLE_LEVEL}"

    @property
    def all_telemetry_filter(self) -> str:
        return f"{self.base}/{_SINGLE_LEVEL}/{TELEMETRY}"

    @property
    def everything_filter(self) -> str:
        return f"{self.base}/{_MULTI_LEVEL}"

    def parse_command(self, topic: str) -> tuple[int, str]:
        """``(board address, command name)`` of a command topic of this bench; :class:`TopicError` names
        the level that does not fit. The command name is not checked against the known commands here."""
        prefix = f"{self.base}/"
        if not topic.startswith(prefix):
            raise TopicError(f"topic {topic!r} is not under {self.base!r}")
        levels = topic[len(prefix) :].split("/")
        if len(levels) != 3 or levels[1] != CMD:
            raise TopicError(f"topic {topic!r} is not a command topic '{self.base}/<board>/{CMD}/<command>'")
        board_level, _, command = levels
        if not command:
            raise TopicError(f"topic {topic!r} has an empty command level")
        return parse_board(board_level), command


def _command_level(command: str) -> str:
    if not command or set(command) & _FORBIDDEN_IN_LEVEL:
        raise TopicError(f"command name {command!r} cannot be a topic level")
    return command
