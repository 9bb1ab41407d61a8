"""Register reads through the bridge: how an observer reads a board whose serial port the bridge holds.

A read is not a command: it changes nothing, so the bridge answers it on every board, whether or not its
commands are enabled. It arrives on ``pneumo/v1/<bench>/<board>/cmd/read`` with
``{"registers": ["POSITION", "KS"], "id": 7}`` (names in any case, at most :data:`MAX_READ_NAMES`; the id
optional, echoed) and is answered on ``.../reply/read``::

    {"schema": "pneumo/v1", "bench": "lab-a", "board": "0x10", "command": "read", "id": 7, "ok": true,
     "tick": 5321, "values": {"POSITION": 99.87, "KS": 1.0}, "raw": {"POSITION": 9987, "KS": 1000},
     "units": {"POSITION": "mm", "KS": "N/mm"}}

or ``"ok": false`` with ``"error": {"code", "message", "register"}`` (``BAD_PAYLOAD``,
``UNKNOWN_REGISTER``, ``WRITE_ONLY``, the board's codes, ``LINK_ERROR``). Reads are served one at a time
after the queued commands' turn comes, never delaying a stop (docs/mqtt.md, "Reads").
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable, Mapping

from bench.client import convert
from bench.errors import UsageError
from bench.mqtt.payloads import PayloadError, _envelope, dumps, loads_object
from bench.mqtt.topics import format_board
from protocol.constants import ErrorCode

READ = "read"
"""The command level of a read (``.../<board>/cmd/read``)."""

MAX_READ_NAMES: int = 64
"""Registers one read may name."""

MAX_READ_PAYLOAD_BYTES: int = 4096
READ_QUEUE: int = 32
"""Reads waiting; beyond it a read is answered ``BUSY``."""

RawReader = Callable[[int, list[str]], Awaitable[Mapping[str, int]]]
"""Reads register names from a device as raw integers (``BoardClient.read_raw``)."""
ReplySink = Callable[[str, bytes], None]

log = logging.getLogger(__name__)


class ReadError(Exception):
    def __init__(self, code: str, message: str, register: str | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.register = register


def parse_read(payload: bytes) -> tuple[list[str], str | int | None]:
    """``(register names upper-cased, id)`` of a read payload; :class:`ReadError` (BAD_PAYLOAD) else."""
    if len(payload) > MAX_READ_PAYLOAD_BYTES:
        raise ReadError("BAD_PAYLOAD", f"payload is {len(payload)} bytes; at most {MAX_READ_PAYLOAD_BYTES}")
    try:
        body = loads_object(payload)
    except PayloadError as exc:
        raise ReadError("BAD_PAYLOAD", f'{exc}; send e.g. {{"registers": ["POSITION"]}}') from None
    ident = body.get("id")
    if ident is not None and (isinstance(ident, bool) or not isinstance(ident, str | int)):
        raise ReadError("BAD_PAYLOAD", "'id' must be a string or an integer")
    names = body.get("registers")
    if (
        not isinstance(names, list)
        or not names
        or len(names) > MAX_READ_NAMES
        or not all(isinstance(n, str) and n for n in names)
    ):
        raise ReadError("BAD_PAYLOAD", f"'registers' must be a list of 1..{MAX_READ_NAMES} register names")
    unknown = sorted(set(body) - {"registers", "id"})
    if unknown:
        raise ReadError("BAD_PAYLOAD", f"a read takes 'registers' and 'id', not {', '.join(unknown)}")
    return [name.upper() for name in names], ident


def _id_of(payload: bytes) -> str | int | None:
    try:
        return parse_read(payload)[1]
    except ReadError:
        try:
            ident = loads_object(payload).get("id")
        except PayloadError:
            return None
        return ident if isinstance(ident, str | int) and not isinstance(ident, bool) else None


class ReadService:
    """Answers the reads of one bench (see the module doc); :meth:`handle` never waits."""

    def __init__(
        self,
        bench_id: str,
        reader: RawReader,
        reply: ReplySink,
        reply_topic: Callable[[int, str], str],
        tick: Callable[[], int | None],
    ) -> None:
        self._bench = bench_id
        self._reader = reader
        self._reply = reply
        self._reply_topic = reply_topic
        self._tick = tick
        self._queue: asyncio.Queue[tuple[int, list[str], str | int | None]] = asyncio.Queue(READ_QUEUE)
        self._worker: asyncio.Task[None] | None = None
        self.served = 0
        self.refused = 0

    def start(self) -> None:
        if self._worker is None:
            self._worker = asyncio.get_running_loop().create_task(self._work(), name="mqtt-reads")

    async def close(self) -> None:
        if self._worker is not None:
            self._worker.cancel()
            await asyncio.gather(self._worker, return_exceptions=True)
            self._worker = None

    def handle(self, board: int, payload: bytes) -> None:
        try:
            names, ident = parse_read(payload)
        except ReadError as exc:
            self._error(board, _id_of(payload), exc)
            return
        try:
            self._queue.put_nowait((board, names, ident))
        except asyncio.QueueFull:
            self._error(board, ident, ReadError("BUSY", "too many reads queued; retry"))

    async def _work(self) -> None:
        while True:
            board, names, ident = await self._queue.get()
            try:
                regs = convert.readable(board, names)
                raw = await self._reader(board, [reg.name for reg in regs])
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # a name the table refuses, the board's refusal, the link
                self._error(board, ident, _read_error(exc))
                continue
            self.served += 1
            body = _envelope(self._bench, board)
            body.update(command=READ, id=ident, ok=True, tick=self._tick())
            body["values"] = {reg.name: convert.engineering(reg, raw[reg.name]) for reg in regs}
            body["raw"] = {reg.name: raw[reg.name] for reg in regs}
            body["units"] = {reg.name: reg.unit for reg in regs}
            self._reply(self._reply_topic(board, READ), dumps(body))

    def _error(self, board: int, ident: str | int | None, error: ReadError) -> None:
        self.refused += 1
        log.info("read of %s refused: %s %s", format_board(board), error.code, error)
        body = _envelope(self._bench, board)
        body.update(command=READ, id=ident, ok=False)
        body["error"] = {"code": error.code, "message": str(error), "register": error.register}
        self._reply(self._reply_topic(board, READ), dumps(body))


def _read_error(exc: Exception) -> ReadError:
    code = getattr(exc, "code_name", None)
    if isinstance(code, str):
        return ReadError(code, str(exc), getattr(exc, "register", None))
    number = getattr(exc, "code", None)
    if isinstance(number, int) and number in ErrorCode._value2member_map_:
        return ReadError(ErrorCode(number).name, str(exc), getattr(exc, "register", None))
    if isinstance(exc, UsageError):
        name = getattr(exc, "register", None)
        return ReadError("UNKNOWN_REGISTER", str(exc), name if isinstance(name, str) else None)
    return ReadError("LINK_ERROR", f"{type(exc).__name__}: {exc}")
