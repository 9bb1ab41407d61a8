"""Guarded commands from the broker: parsing and validation (pure), and the service that applies them.

Commands arrive on ``pneumo/v1/<bench>/<board>/cmd/<command>`` with a JSON object payload; every payload
may carry ``"id"`` (a string or integer, echoed in the reply). The answer goes to
``.../<board>/reply/<command>`` (see :func:`bench.mqtt.payloads.encode_reply`).

==========  ===================================================  ==========================
command     payload                                              register written
==========  ===================================================  ==========================
setpoint    exactly one of ``{"position_mm": 100.0}``            POSITION_SETPOINT (position,
            ``{"force_n": 20.0}``, ``{"pwm": 80}``               compliance target),
                                                                 FORCE_SETPOINT, PWM_OPEN_LOOP
ks          ``{"ks_n_per_mm": 1.0}``                             KS
mode        ``{"mode": "position"}`` (a MODE name or its code)   MODE
renew       ``{}`` or ``{"lease_ms": 3000}``                     (none: renews the lease)
stop        ``{}`` or empty; anything else is ignored            MODE = idle (valves closed)
==========  ===================================================  ==========================

Leases: a command that is applied makes the bridge hold the board's control for ``lease_ms`` (any command
but stop may carry it; ``DEFAULT_LEASE_MS`` by default, at most the bridge's ``--max-lease-ms``): the
bridge keeps the board's host watchdog fed while the lease runs and puts the board idle when it lapses.
A commander that keeps a board moving renews the lease (any command, or ``renew``) before it ends; one that
dies or loses the broker lets the board go idle within its lease.

Replies say what the board applies, not what was asked: the bridge reads back every register it wrote, and
a value the board bounds by another register (an open-loop PWM beyond ``PWM_LIMIT``) is answered as the board
drives it, with ``requested`` holding what was asked and ``limited_by`` the register that bounded it.

Rules: commands are off unless the board is enabled (``--enable-commands 0x10``); a command to a board
that is not enabled is answered ``COMMANDS_DISABLED`` and changes nothing. Each value is validated like a
register write with the protocol's table (:func:`protocol.values.to_raw`): a bad value is answered with the
protocol's error code (``OUT_OF_RANGE``...) and the register, and is never sent to the board. What the board
refuses (``WRONG_MODE``, ``FAULT_ACTIVE``...) is answered with the board's code. ``stop`` always works on an
enabled board: its payload is not validated, it does not wait behind queued commands, it cancels the
commands of that board still queued (answered ``CANCELLED``), and if a command was in flight to the board
when the stop came, the stop is written again after it (the board ends idle whatever order they landed in).
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Awaitable, Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

from bench.mqtt.payloads import PayloadError, encode_reply, loads_object
from bench.mqtt.topics import format_board
from protocol.constants import ErrorCode, Mode
from protocol.errors import RegisterError
from protocol.registers import by_name
from protocol.values import to_raw

COMMAND_QUEUE: int = 64
"""Commands waiting for the board; beyond it a command is answered ``BUSY`` without being applied."""

MAX_COMMAND_PAYLOAD_BYTES: int = 1024
"""Largest command payload parsed; a bigger one is answered ``BAD_PAYLOAD``."""

MAX_CORRELATION_ID_LEN: int = 128
"""Longest ``id`` a command may carry (echoed in the reply)."""

DEFAULT_LEASE_MS: int = 3000
"""How long an applied command holds the board when it says nothing (``lease_ms``)."""

MAX_LEASE_MS: int = 60_000
"""The longest lease a command may ask for unless the bridge is told otherwise (``--max-lease-ms``)."""

log = logging.getLogger(__name__)

SETPOINT = "setpoint"
KS = "ks"
MODE = "mode"
STOP = "stop"
RENEW = "renew"
COMMANDS: tuple[str, ...] = (SETPOINT, KS, MODE, RENEW, STOP)

SETPOINT_KEYS: dict[str, str] = {
    "position_mm": "POSITION_SETPOINT",
    "force_n": "FORCE_SETPOINT",
    "pwm": "PWM_OPEN_LOOP",
}
"""Payload key of a setpoint -> the register it writes (its unit is the register's)."""

REQUESTED_KEY = "requested"
"""Key of a reply's ``applied`` object holding what was asked where the board applies something else."""

LIMITED_KEY = "limited_by"
"""Key of a reply's ``applied`` object: written register -> the register that bounded it."""

KS_KEY = "ks_n_per_mm"
MODE_KEY = "mode"
ID_KEY = "id"
LEASE_KEY = "lease_ms"
MODE_NAMES: dict[str, Mode] = {mode.name.lower(): mode for mode in Mode}

# Reply error codes that are not the board's (the board's are protocol ErrorCode names).
COMMANDS_DISABLED = "COMMANDS_DISABLED"
UNKNOWN_COMMAND = "UNKNOWN_COMMAND"
BAD_PAYLOAD = "BAD_PAYLOAD"
BAD_VALUE = "BAD_VALUE"
BUSY = "BUSY"
CANCELLED = "CANCELLED"
LINK_ERROR = "LINK_ERROR"


class CommandError(Exception):
    """Why a command was not applied: ``code`` (an ErrorCode name or one of this module's codes), the
    register concerned if any, and a message a person can act on."""

    def __init__(self, code: str, message: str, register: str | None = None) -> None:
        self.code = code
        self.register = register
        super().__init__(message)

    def as_reply(self) -> dict[str, Any]:
        return {"code": self.code, "message": str(self), "register": self.register}


@dataclass(frozen=True, slots=True)
class Command:
    """A validated command: the register writes (engineering values, already quantised to the register's
    resolution and range-checked) to apply atomically to ``board``."""

    board: int
    name: str
    writes: Mapping[str, float]
    correlation_id: str | int | None = None
    lease_ms: int | None = None
    """How long the bridge holds the board after applying it (None: a stop, which releases it)."""


def parse_command(board: int, name: str, payload: bytes, max_lease_ms: int = MAX_LEASE_MS) -> Command:
    """Validate one command against the protocol's register table; raise :class:`CommandError`.

    Nothing here touches the board: a command that fails here is never sent.
    """
    if name not in COMMANDS:
        raise CommandError(UNKNOWN_COMMAND, f"unknown command {name!r}; known: {', '.join(COMMANDS)}")
    if name == STOP:
        return Command(board, STOP, {"MODE": float(Mode.IDLE)}, _stop_id(payload))
    body = _body(payload)
    correlation_id = _correlation_id(body)
    lease_ms = _lease_ms(body, max_lease_ms)
    fields = {k: v for k, v in body.items() if k not in (ID_KEY, LEASE_KEY)}
    if name == RENEW:
        _only(fields, (), name)
        return Command(board, name, {}, correlation_id, lease_ms)
    command = _parse_writes(board, name, fields, correlation_id)
    return Command(board, name, command, correlation_id, lease_ms)


def _lease_ms(body: Mapping[str, Any], max_lease_ms: int) -> int:
    value = body.get(LEASE_KEY, DEFAULT_LEASE_MS)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= max_lease_ms:
        raise CommandError(
            BAD_VALUE, f"{LEASE_KEY} must be an integer of 1..{max_lease_ms} ms, got {value!r}", None
        )
    return value


def _parse_writes(
    board: int, name: str, fields: Mapping[str, Any], correlation_id: str | int | None
) -> Mapping[str, float]:
    if name == SETPOINT:
        given = [k for k in fields if k in SETPOINT_KEYS]
        _only(fields, SETPOINT_KEYS, name)
        if len(given) != 1:
            raise CommandError(
                BAD_PAYLOAD, f"setpoint needs exactly one of {', '.join(SETPOINT_KEYS)}; got {len(given)}"
            )
        register = SETPOINT_KEYS[given[0]]
        return {register: _checked(register, fields[given[0]], given[0])}
    if name == KS:
        _only(fields, (KS_KEY,), name)
        if KS_KEY not in fields:
            raise CommandError(BAD_PAYLOAD, f"ks needs {KS_KEY!r} (stiffness in N/mm)")
        return {"KS": _checked("KS", fields[KS_KEY], KS_KEY)}
    _only(fields, (MODE_KEY,), name)
    if MODE_KEY not in fields:
        raise CommandError(BAD_PAYLOAD, f"mode needs {MODE_KEY!r}: one of {', '.join(MODE_NAMES)}")
    return {"MODE": float(_mode(fields[MODE_KEY]))}


def _body(payload: bytes) -> dict[str, Any]:
    if len(payload) > MAX_COMMAND_PAYLOAD_BYTES:
        raise CommandError(
            BAD_PAYLOAD, f"payload is {len(payload)} bytes; at most {MAX_COMMAND_PAYLOAD_BYTES}"
        )
    if not payload.strip():
        return {}
    try:
        return loads_object(payload)
    except PayloadError as exc:
        raise CommandError(BAD_PAYLOAD, f'{exc}; send a JSON object such as {{"position_mm": 100}}') from None


def _correlation_id(body: Mapping[str, Any]) -> str | int | None:
    value = body.get(ID_KEY)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise CommandError(BAD_PAYLOAD, f"{ID_KEY!r} must be a string or an integer")
    if isinstance(value, str) and len(value) > MAX_CORRELATION_ID_LEN:
        raise CommandError(BAD_PAYLOAD, f"{ID_KEY!r} is longer than {MAX_CORRELATION_ID_LEN} characters")
    return value


def _stop_id(payload: bytes) -> str | int | None:
    """The id of a stop command if one can be read; a stop is applied whatever its payload holds."""
    try:
        return _correlation_id(_body(payload))
    except CommandError:
        return None


def _only(fields: Mapping[str, Any], allowed: Collection[str], command: str) -> None:
    unknown = sorted(set(fields) - set(allowed) - {ID_KEY, LEASE_KEY})
    if unknown:
        takes = ", ".join((*allowed, LEASE_KEY, ID_KEY))
        raise CommandError(
            BAD_PAYLOAD, f"{command} does not take {', '.join(map(repr, unknown))}; it takes {takes}"
        )


def _checked(register: str, value: Any, key: str) -> float:
    """The value as the board will hold it (raw * scale), after the protocol's range check."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CommandError(BAD_VALUE, f"{key} must be a finite number, got {value!r}", register)
    try:
        raw = to_raw(register, float(value))
    except RegisterError as exc:
        raise CommandError(exc.code.name, str(exc), register) from None
    return raw * by_name(register).scale


def _mode(value: Any) -> Mode:
    if isinstance(value, str) and value.lower() in MODE_NAMES:
        return MODE_NAMES[value.lower()]
    if isinstance(value, int) and not isinstance(value, bool) and value in {int(m) for m in Mode}:
        return Mode(value)
    raise CommandError(
        BAD_VALUE,
        f"mode {value!r} is not one of {', '.join(MODE_NAMES)} (or their codes 0..{max(Mode)})",
        "MODE",
    )


BoardWriter = Callable[[int, Mapping[str, float]], Awaitable[object]]
"""Writes ``{register name: engineering value}`` to a board atomically (``BoardClient.write``); raises
the bench's ``DeviceError`` (with ``code_name`` and ``register``) when the board refuses."""

BoardReader = Callable[[int, list[str]], Awaitable[Mapping[str, float]]]
"""Reads ``[register name]`` from a board in engineering units (``BoardClient.read``)."""

LIMITED_BY: dict[str, str] = {"PWM_OPEN_LOOP": "PWM_LIMIT"}
"""Register written -> the register bounding what the board drives from it: open loop sends the duty to the
valves clamped to +-PWM_LIMIT (docs/protocol.md)."""

ReplySink = Callable[[str, bytes], None]
"""Publishes a reply: ``(topic, payload)``; must not block (the publisher's queue)."""

Holder = Callable[[int, int | None], Awaitable[object]]
"""Holds a board's control for a lease of so many ms (``BoardClient.claim``), or releases it (None)."""


@dataclass(slots=True)
class CommandStats:
    received: int = 0
    applied: int = 0
    rejected: int = 0
    by_code: dict[str, int] = field(default_factory=dict)


class CommandService:
    """Serves the command topics of one bench.

    :meth:`handle` is called for every incoming command message and never waits: it validates, answers
    errors at once, and queues valid commands for one worker task that applies them to the board in
    arrival order (a slow board never stalls the MQTT receiver). ``stop`` is applied at once by its own
    task and cancels the board's queued commands.
    """

    def __init__(
        self,
        bench_id: str,
        enabled_boards: Collection[int],
        known_boards: Collection[int],
        writer: BoardWriter,
        reply: ReplySink,
        reply_topic: Callable[[int, str], str],
        on_applied: Callable[[Command], None] | None = None,
        *,
        holder: Holder | None = None,
        reader: BoardReader | None = None,
        max_lease_ms: int = MAX_LEASE_MS,
    ) -> None:
        unknown = sorted(set(enabled_boards) - set(known_boards))
        if unknown:
            known = ", ".join(format_board(b) for b in sorted(known_boards)) or "none"
            raise ValueError(
                f"commands enabled for {', '.join(format_board(b) for b in unknown)}, "
                f"not a board of this bench ({known})"
            )
        self._bench = bench_id
        self._enabled = frozenset(enabled_boards)
        self._known = frozenset(known_boards)
        self._writer = writer
        self._reply = reply
        self._reply_topic = reply_topic
        self._on_applied = on_applied
        self._holder = holder
        self._reader = reader
        self._max_lease_ms = max_lease_ms
        self._queue: asyncio.Queue[Command] = asyncio.Queue(maxsize=COMMAND_QUEUE)
        self._worker: asyncio.Task[None] | None = None
        self._stops: set[asyncio.Task[None]] = set()
        self._stop_generation: dict[int, int] = {}
        self.stats = CommandStats()

    @property
    def enabled_boards(self) -> frozenset[int]:
        return self._enabled

    def start(self) -> None:
        if self._worker is None:
            self._worker = asyncio.get_running_loop().create_task(self._work(), name="mqtt-commands")

    async def close(self) -> None:
        tasks = [t for t in (self._worker, *self._stops) if t is not None]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        self._worker = None

    def handle(self, board: int, name: str, payload: bytes) -> None:
        """One command message (topic already parsed into board and name). Never blocks."""
        self.stats.received += 1
        if board not in self._known:
            self._reject(
                board,
                name,
                _stop_id(payload),
                CommandError("NO_SUCH_BOARD", f"no board {format_board(board)} on this bench"),
            )
            return
        if board not in self._enabled:
            self._reject(
                board,
                name,
                _stop_id(payload),
                CommandError(
                    COMMANDS_DISABLED,
                    f"commands are disabled for board {format_board(board)}; "
                    f"start the bridge with --enable-commands {format_board(board)}",
                ),
            )
            return
        try:
            command = parse_command(board, name, payload, self._max_lease_ms)
        except CommandError as exc:
            self._reject(board, name, _stop_id(payload), exc)
            return
        if command.name == STOP:
            self._stop_generation[board] = self._stop_generation.get(board, 0) + 1
            self._cancel_queued(board)
            task = asyncio.get_running_loop().create_task(self._apply(command), name="mqtt-stop")
            self._stops.add(task)
            task.add_done_callback(self._stops.discard)
            return
        try:
            self._queue.put_nowait(command)
        except asyncio.QueueFull:
            self._reject(
                board, name, command.correlation_id, CommandError(BUSY, "too many commands queued; retry")
            )

    async def _work(self) -> None:
        while True:
            command = await self._queue.get()
            generation = self._stop_generation.get(command.board, 0)
            await self._apply(command)
            if self._stop_generation.get(command.board, 0) != generation:
                # A stop arrived while this command was in flight and may have landed before it: stop
                # again, so the board is idle whatever order the two writes took.
                await self._apply(Command(command.board, STOP, {"MODE": float(Mode.IDLE)}, None), quiet=True)

    async def _apply(self, command: Command, *, quiet: bool = False) -> None:
        applied: dict[str, Any] = dict(command.writes)
        try:
            if command.name == STOP and self._holder is not None:
                await self._holder(command.board, None)
            if command.writes:
                await self._writer(command.board, dict(command.writes))
                if self._reader is not None and not quiet:
                    applied = await self._as_applied(command)
            if command.lease_ms is not None and self._holder is not None:
                await self._holder(command.board, command.lease_ms)
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # the board's refusal or a link failure: answered, never raised
            if quiet:
                log.warning("repeated stop of %s failed: %s", format_board(command.board), exc)
            else:
                self._reject(command.board, command.name, command.correlation_id, _board_error(exc))
            return
        if quiet:
            return
        self.stats.applied += 1
        if command.lease_ms is not None and self._holder is not None:
            applied[LEASE_KEY] = command.lease_ms
        self._send(command.board, command.name, command.correlation_id, applied=applied)
        if self._on_applied is not None:
            self._on_applied(command)

    async def _as_applied(self, command: Command) -> dict[str, Any]:
        """The written registers as the board holds and drives them (read back after the write)."""
        assert self._reader is not None
        names = list(command.writes)
        bounds = {name: LIMITED_BY[name] for name in names if name in LIMITED_BY}
        values = await self._reader(command.board, [*names, *sorted(set(bounds.values()) - set(names))])
        applied: dict[str, Any] = {name: values[name] for name in names}
        requested: dict[str, Any] = {}
        for name, bound in bounds.items():
            limit = abs(values[bound])
            if abs(applied[name]) > limit:
                requested[name] = applied[name]
                applied[name] = math.copysign(limit, applied[name])
                applied.setdefault(LIMITED_KEY, {})[name] = bound
        for name in names:
            if name not in requested and applied[name] != command.writes[name]:
                requested[name] = command.writes[name]
        if requested:
            applied[REQUESTED_KEY] = requested
        return applied

    def _cancel_queued(self, board: int) -> None:
        keep: list[Command] = []
        while not self._queue.empty():
            queued = self._queue.get_nowait()
            if queued.board == board:
                self._reject(
                    board, queued.name, queued.correlation_id, CommandError(CANCELLED, "cancelled by stop")
                )
            else:
                keep.append(queued)
        for queued in keep:
            self._queue.put_nowait(queued)

    def _reject(self, board: int, name: str, correlation_id: str | int | None, error: CommandError) -> None:
        self.stats.rejected += 1
        self.stats.by_code[error.code] = self.stats.by_code.get(error.code, 0) + 1
        log.info("command %s to %s rejected: %s %s", name, format_board(board), error.code, error)
        self._send(board, name, correlation_id, error=error.as_reply())

    def _send(
        self,
        board: int,
        name: str,
        correlation_id: str | int | None,
        *,
        applied: Mapping[str, Any] | None = None,
        error: Mapping[str, Any] | None = None,
    ) -> None:
        payload = encode_reply(self._bench, board, name, correlation_id, applied=applied, error=error)
        self._reply(self._reply_topic(board, name), payload)


def _board_error(exc: Exception) -> CommandError:
    """A board refusal (``DeviceError``: ``code_name``, ``register``) or a link failure, as a reply error."""
    code = getattr(exc, "code_name", None)
    if isinstance(code, str):
        return CommandError(code, str(exc), getattr(exc, "register", None))
    number = getattr(exc, "code", None)  # the client's own refusal (InvalidRegisterValue) carries the number
    if isinstance(number, int) and number in ErrorCode._value2member_map_:
        return CommandError(ErrorCode(number).name, str(exc), getattr(exc, "register", None))
    return CommandError(LINK_ERROR, f"{type(exc).__name__}: {exc}")
