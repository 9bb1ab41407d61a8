"""The async client of a board (bridge, actuator boards, simulation fixture) over any pyserial URL.

    async with await BoardClient.connect("/dev/ttyUSB0") as client:
        print(await client.identify(0x10))
        await client.write(0x10, {"POSITION_SETPOINT": 100.0, "MODE": 2})
        await client.configure_stream(1, [0x10])
        async for sample in client.telemetry(0x10): ...

Everything goes through the protocol over the link, exactly as to real hardware. One reader (the link's
callback) decodes every frame: replies resolve the request in flight, telemetry fans out to per-board
queues that never block the reader.

A client is an owner (it may command) or, with ``observer=True``, an observer: it identifies, reads and
streams telemetry, and refuses here, before anything is sent, to write, feed a watchdog or grant device
time (docs/protocol.md, "Ownership"). An owner records that it holds the port (:mod:`bench.client.holders`),
so a program refused the port is told who holds it; a refusal names the holder and how to reach it.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from types import TracebackType
from typing import Any

from bench.client import convert, holders
from bench.client.fanout import TelemetryHub, TelemetryStats
from bench.client.feeding import WatchdogFeeder
from bench.client.identity import DeviceIdentity, identity_from_reply
from bench.client.ownership import Claim
from bench.client.requests import RequestChannel, RequestStats
from bench.client.stream import TELEMETRY_QUEUE_SAMPLES, TelemetryStream
from bench.client.timing import (
    REPLY_MARGIN_S,
    RETRY_ATTEMPTS,
    RETRY_BACKOFF,
    TICK_POLL_MAX_S,
    TICK_POLL_S,
    reply_timeout_s,
)
from bench.errors import (
    DeviceError,
    FaultActive,
    FixtureAbsent,
    IncompatibleProtocol,
    LinkClosed,
    NoAnswer,
    PortBusy,
    UsageError,
    WrongDevice,
)
from bench.records import sample_from_wire
from bench.transport import Link, open_link
from protocol.codec import DELIMITER, Decoder, DecoderStats, FrameError, FrameErrorKind
from protocol.constants import (
    BRIDGE_ADDRESS,
    DEFAULT_BAUD,
    FIXTURE_ADDRESS,
    HOST_HOLD_TIMEOUT_MS,
    MAX_READ_REGISTERS,
    MAX_STREAM_BOARDS,
    MAX_SYNC_ENTRIES,
    MAX_TELEMETRY_SAMPLES,
    MAX_WRITE_REGISTERS,
    NO_REGISTER,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    REQUEST_TYPES,
    TICK_PERIOD_S,
    DeviceKind,
    ErrorCode,
    MessageType,
    Mounting,
    TimeMode,
)
from protocol.legacy import decode_identify_reply_v1, identify_request_v1
from protocol.messages import (
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    KeepAlive,
    Message,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
    sample_ticks,
)
from protocol.register_model import Register
from protocol.registers import device_kind_for_address
from protocol.registers import registers as table_of

TELEMETRY_BATCH_DELAY_TICKS: int = 3
"""Most ticks a sample may wait in the bridge for the frame it shares with later ticks (TELEMETRY_BATCH):
30 ms, within the dashboard's and MQTT's latency budgets and far inside the 20 ticks a lockstep device
runs beyond the last commit, while at 1-2 streamed boards a frame then carries 4 samples, not 1-2
(docs/protocol.md, "Telemetry batching")."""


def telemetry_batch(period_ticks: int) -> int:
    """The TELEMETRY_BATCH a host asks for at ``period_ticks`` (> 0): as many ticks a frame as keep each
    sample within :data:`TELEMETRY_BATCH_DELAY_TICKS` of its tick, at most MAX_TELEMETRY_SAMPLES."""
    return min(MAX_TELEMETRY_SAMPLES, 1 + TELEMETRY_BATCH_DELAY_TICKS // period_ticks)


CREDIT_CHUNK_MAX: int = 0xFFFF
"""CREDIT_TICKS is u16: larger grants go in several writes."""

OTHER_HOST_DETAIL = "another host holds the bridge (it answered OTHER_HOST)"
"""What a host is told when the bridge is held by another one (the holder's name follows when known)."""

HOLD_CLEARS_MARGIN_S: float = 0.3
"""After a holder that has just left, the wait for the bridge's hold to clear is this much longer."""

HOST_ACCEPTS: frozenset[int] = frozenset(t for t in MessageType if t not in REQUEST_TYPES)
"""Message types a host decodes: replies and telemetry. A request coming back (an echoing port, another
host on the line) is an ``unknown_message`` frame error, never mistaken for a reply."""

DAMAGED_FRAME_KINDS: frozenset[FrameErrorKind] = frozenset(
    {
        FrameErrorKind.COBS_ERROR,
        FrameErrorKind.TOO_SHORT,
        FrameErrorKind.BAD_CRC,
        FrameErrorKind.LENGTH_MISMATCH,
        FrameErrorKind.OVERSIZE,
    }
)
"""Frame errors that mean bytes were lost or changed on the link (a NoAnswer then says it loses frames)."""

_FLUSH_RECEIVER = b"\x00"
"""A lone delimiter: ends whatever partial frame the device holds (pyserial may have cut our last one)."""


class BoardClient:
    """Async client of one bench link. Create with :meth:`connect` (or construct, then :meth:`open`)."""

    def __init__(
        self,
        *,
        attempts: int = RETRY_ATTEMPTS,
        backoff: float = RETRY_BACKOFF,
        reply_margin_s: float = REPLY_MARGIN_S,
        telemetry_capacity: int = TELEMETRY_QUEUE_SAMPLES,
        window: int = 1,
        observer: bool = False,
    ) -> None:
        if not isinstance(window, int) or isinstance(window, bool) or window < 1:
            raise UsageError(f"the request window must be a positive number of requests, got {window!r}")
        self.window = window
        """Requests kept in flight (:mod:`bench.client.requests`); lockstep grants use all of it."""
        self._grants: collections.deque[tuple[asyncio.Task[Message], int]] = collections.deque()
        """Lockstep grants sent and not yet settled, with their ticks (only with a window above 1)."""
        self.observer = observer
        """True for a client that only watches and reads (it never commands)."""
        self.holder: holders.HolderHandle | None = None
        """This owner's record of holding the port, from its first accepted command (None before, and
        always for an observer)."""
        self._reach: dict[str, Any] = {}
        self._attempts = attempts
        self._backoff = backoff
        self._margin_s = reply_margin_s
        self._telemetry_capacity = telemetry_capacity
        self._link: Link | None = None
        self._channel: RequestChannel | None = None
        self._decoder = Decoder(accept=HOST_ACCEPTS)
        self._hub = TelemetryHub()
        self._identities: dict[int, DeviceIdentity] = {}
        self._fixture: bool | None = None
        self._lost: BaseException | None = None
        self._legacy_bytes: bytearray | None = None
        self._feeder = WatchdogFeeder(self.keepalive)
        self._granted: int | None = None
        self._commanded: set[int] = set()
        self.url: str | None = None
        self.frame_errors = 0
        self.writes_resolved_by_read_back = 0
        """Writes no attempt was answered, found applied by reading the registers back."""
        self.tick_s: float = TICK_PERIOD_S
        """Device sample time Ts in s: the time base of every tick."""
        self.time_mode: TimeMode | None = None
        """The bridge's TIME_MODE when the client connected (lockstep needs credit to advance)."""
        self.notices: list[str] = []
        """What the client waited for on its own (another host's hold clearing), for the caller to show."""
        self.on_notice: Callable[[str], None] | None = None
        """Called with each notice as it happens (the command line prints it on stderr)."""

    # --- lifecycle ------------------------------------------------------------------------------------
    @classmethod
    async def connect(cls, url: str, baudrate: int = DEFAULT_BAUD, **options: Any) -> BoardClient:
        """Open ``url`` and identify the bridge (see :meth:`open`)."""
        client = cls(**options)
        await client.open(url, baudrate)
        return client

    async def open(self, url: str, baudrate: int = DEFAULT_BAUD) -> DeviceIdentity:
        """Open the link, identify the bridge, read its time mode and telemetry period; return the
        bridge's identity.

        Raises :class:`bench.errors.PortNotFound` / ``PortPermissionDenied`` / ``PortBusy`` for the
        port, :class:`bench.errors.NoAnswer` or ``WrongDevice`` when no pneumo-hil bridge answers,
        :class:`bench.errors.IncompatibleProtocol` for another protocol major.
        """
        if self._link is not None and self._link.is_open:
            raise UsageError(f"client is already open on {self.url}")
        self._new_session()
        try:
            self._link = await open_link(url, _Receiver(self), baudrate=baudrate)
        except PortBusy as exc:
            refusal = holders.describe_refusal(url, HOST_HOLD_TIMEOUT_MS / 1e3, bridge=False)
            raise PortBusy(url, f"{exc.detail}; {refusal.message}") from None
        self.url = url
        self._channel = RequestChannel(
            self._link,
            attempts=self._attempts,
            backoff=self._backoff,
            margin_s=self._margin_s,
            damaged_frames=self._damaged_frames,
            window=self.window,
        )
        try:
            self._link.write(_FLUSH_RECEIVER)
            try:
                bridge = await self.identify(BRIDGE_ADDRESS)
            except NoAnswer:
                await self._refuse_protocol_1_board()
                raise
            state = await self.read_raw(BRIDGE_ADDRESS, ["TIME_MODE", "TELEMETRY_PERIOD"])
            try:
                self.time_mode = TimeMode(state["TIME_MODE"])
            except ValueError:
                raise WrongDevice(BRIDGE_ADDRESS, f"unknown TIME_MODE {state['TIME_MODE']}") from None
            self._hub.set_period(state["TELEMETRY_PERIOD"])  # a stream may already run (another session)
        except BaseException:
            await self.close()
            raise
        return bridge

    async def _refuse_protocol_1_board(self) -> None:
        """After no answer in protocol 2: ask once in protocol 1 framing; a board that answers that is
        refused by name (both versions) instead of a bare "no answer"."""
        link = self._require_link()
        request = identify_request_v1(BRIDGE_ADDRESS, 0)
        self._legacy_bytes = bytearray()
        try:
            link.write(request)
            await asyncio.sleep(reply_timeout_s(link.baudrate, len(request), margin_s=self._margin_s))
            frames = bytes(self._legacy_bytes).split(DELIMITER)
        finally:
            self._legacy_bytes = None
        for frame in frames:
            reply = decode_identify_reply_v1(frame)
            if reply is not None:
                device = f"{reply.protocol_major}.{reply.protocol_minor}"
                host = f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}"
                raise IncompatibleProtocol(
                    BRIDGE_ADDRESS,
                    f"the device speaks protocol {device}, this bench protocol {host}: update its firmware",
                )

    def _new_session(self) -> None:
        """Forget everything learnt on a previous link: a reconnected device may be another one."""
        self._link = None
        self._channel = None
        self._decoder = Decoder(accept=HOST_ACCEPTS)
        self._hub = TelemetryHub()
        self._identities = {}
        self._fixture = None
        self._lost = None
        self._granted = None
        self._grants = collections.deque()
        self._commanded = set()
        self.frame_errors = 0

    async def reconnect(self) -> DeviceIdentity:
        """Close the link (if still open) and open the same URL again, e.g. after DeviceDisconnected.
        Telemetry streams of the old link have ended; subscribe again."""
        if self.url is None:
            raise UsageError("reconnect needs a client that was opened before")
        baudrate = self._link.baudrate if self._link is not None else DEFAULT_BAUD
        await self.close()
        return await self.open(self.url, baudrate)

    async def close(self) -> None:
        """Close the link; telemetry iterators end after their queued samples. Idempotent. The boards this
        client held are no longer fed: they go safe within their watchdog time."""
        await self._feeder.stop()
        grants, self._grants = list(self._grants), collections.deque()
        for task, _ in grants:
            task.cancel()
        await asyncio.gather(*(task for task, _ in grants), return_exceptions=True)
        link, self._link = self._link, None
        if link is not None:
            await link.close()
        if self.holder is not None:
            self.holder.release()

    async def __aenter__(self) -> BoardClient:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    @property
    def is_open(self) -> bool:
        return self._link is not None and self._link.is_open

    @property
    def baudrate(self) -> int:
        return self._require_link().baudrate

    @property
    def link_kind(self) -> str:
        """How the link does its I/O (``asyncio-serial``, ``asyncio-socket``, ``thread``)."""
        return self._require_link().kind

    @property
    def request_stats(self) -> RequestStats:
        """The request channel's counters of this session (kept after :meth:`close`)."""
        return self._channel.stats if self._channel is not None else RequestStats()

    def _require_link(self) -> Link:
        if self._link is None:
            raise LinkClosed("client is not open")
        return self._link

    def _require_channel(self) -> RequestChannel:
        if self._channel is None or self._link is None:
            if self._lost is not None:
                raise self._lost
            raise LinkClosed("client is not open")
        return self._channel

    async def _request(self, build: Callable[[int], Message], what: str) -> Message:
        channel = self._require_channel()
        reply = await channel.request(build, what)
        if isinstance(reply, ErrorReply) and reply.code == ErrorCode.OTHER_HOST:
            reply = await self._after_other_host(build, what)
        if self.holder is None and not self.observer and _commands(channel.last_request):
            self.holder = holders.hold(self.url or "", self._reach)  # it holds the port from now on
        if isinstance(reply, WriteReply):
            self._hub.note_tick(reply.tick)
        if isinstance(reply, ErrorReply):
            raise await self._device_error(reply, what)
        return reply

    async def _after_other_host(self, build: Callable[[int], Message], what: str) -> Message:
        """The bridge is held by another host: if it has just let go (its record says so), wait until its
        hold clears and ask once more; else raise PortBusy naming it and how to reach it."""
        url = self.url or "the port"
        hold_s = HOST_HOLD_TIMEOUT_MS / 1e3
        refusal = holders.describe_refusal(url, hold_s, bridge=True, own=self.holder)
        if refusal.wait_s is not None:
            note = f"{refusal.message}: waiting {refusal.wait_s + HOLD_CLEARS_MARGIN_S:.1f} s"
            self.notices.append(note)
            if self.on_notice is not None:
                self.on_notice(note)
            await asyncio.sleep(refusal.wait_s + HOLD_CLEARS_MARGIN_S)
            reply = await self._require_channel().request(build, what)
            if not (isinstance(reply, ErrorReply) and reply.code == ErrorCode.OTHER_HOST):
                return reply
            refusal = holders.describe_refusal(url, hold_s, bridge=True, own=self.holder)
        raise PortBusy(url, f"{OTHER_HOST_DETAIL}: {refusal.message}")

    async def _device_error(self, reply: ErrorReply, what: str) -> DeviceError:
        """The error for a refusal; FAULT_ACTIVE names the latched faults (read from the board) and how to
        clear them."""
        error = _device_error(reply, what)
        if reply.code != ErrorCode.FAULT_ACTIVE:
            return error
        if device_kind_for_address(reply.board) is not DeviceKind.ACTUATOR:
            return error
        try:
            raw = await self._read_registers(reply.board, convert.readable(reply.board, ["FAULTS"]))
        except Exception:  # the error stands without the names
            return error
        return FaultActive(error, int(next(iter(raw.values()))))

    def reach(self, **hints: Any) -> None:
        """How other programs reach the boards through this one (its MQTT bench, its dashboard page...):
        written into its holder record (:class:`bench.client.holders.HolderRecord`), so a program refused
        the port is told."""
        self._reach.update(hints)
        if self.holder is not None:
            self.holder.update(**hints)

    def _require_owner(self, what: str) -> None:
        """An observer never commands: refused here, nothing is sent."""
        if self.observer:
            raise UsageError(
                f"this client observes (it only watches and reads): it does not {what}; "
                "commands go through the program that holds the board"
            )

    # --- identity -------------------------------------------------------------------------------------
    async def identify(self, address: int) -> DeviceIdentity:
        """Ask the device at ``address`` who it is; checks its protocol major and its device kind."""
        kind = convert.device_kind(address)
        reply = await self._request(lambda seq: IdentifyRequest(address, seq), "identify")
        if not isinstance(reply, IdentifyReply):
            raise WrongDevice(address, f"answered identify with {type(reply).__name__}")
        identity = identity_from_reply(reply, kind)
        self._identities[address] = identity
        return identity

    async def _ensure_contacted(self, address: int) -> None:
        """Identify a device before the first write to it this session, so that the first write can
        never be mistaken by the device for a retry of the previous session's last request."""
        if address not in self._identities:
            await self.identify(address)

    # --- registers ------------------------------------------------------------------------------------
    async def read(self, address: int, names: Iterable[str]) -> dict[str, float | int]:
        """Register values in engineering units (the protocol table's scale and unit), by name.

        More than 11 names take several ReadRequests (values may then come from different ticks).
        """
        regs = convert.readable(address, names)
        raw = await self._read_registers(address, regs)
        return {reg.name: convert.engineering(reg, raw[reg.address]) for reg in regs}

    async def read_raw(self, address: int, names: Iterable[str]) -> dict[str, int]:
        """Register values as the raw integers the board holds, by name."""
        regs = convert.readable(address, names)
        raw = await self._read_registers(address, regs)
        return {reg.name: raw[reg.address] for reg in regs}

    async def _read_registers(self, address: int, regs: Sequence[Register]) -> dict[int, int]:
        values: dict[int, int] = {}
        for start in range(0, len(regs), MAX_READ_REGISTERS):
            values.update(
                await self._read_chunk(
                    address, tuple(r.address for r in regs[start : start + MAX_READ_REGISTERS])
                )
            )
        return values

    async def _read_chunk(self, address: int, chunk: tuple[int, ...]) -> dict[int, int]:
        """One ReadRequest; when no attempt is answered, the halves are read apart: on a link that loses
        bytes a long reply fails far more often than two short ones (a read changes nothing, so reading
        again is harmless; the values may then come from two ticks, as a read of more than 11 does)."""
        try:
            reply = await self._request(
                lambda seq: ReadRequest(address, seq, chunk),
                f"read of {len(chunk)} registers at 0x{address:02X}",
            )
        except NoAnswer:
            if len(chunk) < 2:
                raise
            half = len(chunk) // 2
            return {
                **await self._read_chunk(address, chunk[:half]),
                **await self._read_chunk(address, chunk[half:]),
            }
        if not isinstance(reply, ReadReply):
            raise WrongDevice(address, f"answered a read with {type(reply).__name__}")
        got = reply.as_dict()
        missing = [f"0x{r:02X}" for r in chunk if r not in got]
        if missing:
            raise WrongDevice(address, f"read reply lacks registers {', '.join(missing)}")
        return got

    async def write(self, address: int, values: Mapping[str, float]) -> int:
        """Write registers atomically (all or none) from engineering values; return the device tick.

        Values are converted and range-checked by the protocol table before anything is sent
        (:class:`bench.errors.InvalidRegisterValue`); a write the board refuses raises
        :class:`bench.errors.DeviceError` with the protocol error code and the register name.
        """
        pairs = convert.raw_writes(address, values)
        return await self._write_pairs(address, pairs)

    async def write_raw(self, address: int, values: Mapping[str, int]) -> int:
        """Write raw integer register values atomically; only the board checks them."""
        return await self._write_pairs(address, convert.raw_pairs(address, values))

    async def _write_pairs(self, address: int, pairs: Sequence[tuple[Register, int]]) -> int:
        self._require_owner("write registers")
        if len(pairs) > MAX_WRITE_REGISTERS:
            raise UsageError(
                f"an atomic write holds at most {MAX_WRITE_REGISTERS} registers, got {len(pairs)}: split it "
                "(gain banks are idle-only, so two writes are safe while the board is idle)"
            )
        await self._ensure_contacted(address)
        if convert.device_kind(address) is DeviceKind.ACTUATOR:
            self._commanded.add(address)
        writes = tuple((reg.address, raw) for reg, raw in pairs)
        names = ", ".join(reg.name for reg, _ in pairs)
        try:
            reply = await self._request(lambda seq: WriteRequest(address, seq, writes), f"write of {names}")
        except NoAnswer as exc:
            return await self._resolve_unanswered_write(address, pairs, exc)
        if not isinstance(reply, WriteReply):
            raise WrongDevice(address, f"answered a write with {type(reply).__name__}")
        return reply.tick

    async def _resolve_unanswered_write(
        self, address: int, pairs: Sequence[tuple[Register, int]], error: NoAnswer
    ) -> int:
        """No attempt of a write was answered: the device may have applied it and only the replies were lost.
        Read the registers back; if they hold what was written, the write is taken as applied and the
        device's tick returned (in lockstep the device waits there), else the NoAnswer stands. A write of
        a register that cannot be read back stays unresolved."""
        if not all(reg.readable for reg, _ in pairs):
            raise error
        try:
            back = await self._read_registers(address, [reg for reg, _ in pairs])
        except NoAnswer:
            raise error from None
        if any(back[reg.address] != raw for reg, raw in pairs):
            raise error
        self.writes_resolved_by_read_back += 1
        return await self.device_tick()

    async def snapshot(self, address: int) -> dict[str, float | int]:
        """Every readable register of the device, in engineering units (for run metadata)."""
        kind = convert.device_kind(address)
        regs = [reg for reg in table_of(kind) if reg.readable]
        raw = await self._read_registers(address, regs)
        return {reg.name: convert.engineering(reg, raw[reg.address]) for reg in regs}

    # --- synchronised writes ----------------------------------------------------------------------------
    async def sync_write(self, writes: Mapping[int, Mapping[str, float]], at_tick: int = 0) -> int:
        """One SyncWrite (general call): each board's registers applied together at the start of device
        tick ``at_tick`` (0 = the next tick). Engineering values, checked before sending. At most 8
        entries in all. Returns the device tick when the bridge accepted it; a write for a tick already
        run raises DeviceError(TOO_LATE), a full schedule DeviceError(QUEUE_FULL)."""
        entries: list[tuple[int, int, int]] = []
        for board, values in writes.items():
            if convert.device_kind(board) is not DeviceKind.ACTUATOR:
                raise UsageError(f"sync_write goes to actuator boards; 0x{board:02X} is not one")
            entries.extend((board, reg.address, raw) for reg, raw in convert.raw_writes(board, values))
        return await self._sync(entries, at_tick)

    async def sync_write_raw(self, writes: Mapping[int, Mapping[str, int]], at_tick: int = 0) -> int:
        """:meth:`sync_write` with raw integer values (only the boards check them)."""
        entries = [
            (board, reg.address, raw)
            for board, values in writes.items()
            for reg, raw in convert.raw_pairs(board, values)
        ]
        return await self._sync(entries, at_tick)

    async def _sync(self, entries: Sequence[tuple[int, int, int]], at_tick: int) -> int:
        self._require_owner("send synchronised writes")
        if not entries:
            raise UsageError("sync_write needs at least one register value")
        if len(entries) > MAX_SYNC_ENTRIES:
            raise UsageError(f"a SyncWrite holds at most {MAX_SYNC_ENTRIES} entries, got {len(entries)}")
        if not isinstance(at_tick, int) or not 0 <= at_tick <= 0xFFFF_FFFF:
            raise UsageError(f"at_tick must be a u32 device tick, got {at_tick!r}")
        for board in {board for board, _, _ in entries}:
            await self._ensure_contacted(board)
            self._commanded.add(board)
        reply = await self._request(
            lambda seq: SyncWrite(0, seq, at_tick, tuple(entries)), f"sync write of {len(entries)} entries"
        )
        if not isinstance(reply, WriteReply):
            raise WrongDevice(BRIDGE_ADDRESS, f"answered a sync write with {type(reply).__name__}")
        return reply.tick

    # --- telemetry ------------------------------------------------------------------------------------
    async def configure_stream(self, period_ticks: int, addresses: Sequence[int]) -> int:
        """Stream every ``period_ticks`` ticks (0 = off) the samples of ``addresses``; return the device
        tick. Loss accounting restarts."""
        if not isinstance(period_ticks, int) or not 0 <= period_ticks <= 0xFFFF:
            raise UsageError(f"period_ticks must be 0..65535, got {period_ticks!r}")
        boards = tuple(addresses)
        if len(boards) > MAX_STREAM_BOARDS:
            raise UsageError(f"at most {MAX_STREAM_BOARDS} boards per stream, got {len(boards)}")
        for board in boards:
            if convert.device_kind(board) is not DeviceKind.ACTUATOR:
                raise UsageError(f"only actuator boards stream telemetry; 0x{board:02X} is not one")
        if period_ticks and not self.observer:  # an observer's own stream keeps what the holder set
            await self._ask_for_batching(period_ticks)
        reply = await self._request(
            lambda seq: StreamConfig(BRIDGE_ADDRESS, seq, period_ticks, boards), "stream configuration"
        )
        if not isinstance(reply, WriteReply):
            raise WrongDevice(BRIDGE_ADDRESS, f"answered a stream configuration with {type(reply).__name__}")
        self._hub.set_period(period_ticks)
        return reply.tick

    async def _ask_for_batching(self, period_ticks: int) -> None:
        """Let the bridge put several whole ticks in a frame, each sample delayed at most
        :data:`TELEMETRY_BATCH_DELAY_TICKS`; a bridge without TELEMETRY_BATCH sends a frame per tick."""
        try:
            await self.write_raw(BRIDGE_ADDRESS, {"TELEMETRY_BATCH": telemetry_batch(period_ticks)})
        except DeviceError as exc:
            if exc.code != ErrorCode.UNKNOWN_REGISTER:
                raise

    def telemetry(self, address: int, capacity: int | None = None) -> TelemetryStream:
        """An async iterator of ``address``'s samples from now on, with lost-sample accounting
        (``sample.gap``). Its queue holds ``capacity`` samples; beyond that samples are dropped and
        counted (``stream.dropped``), never blocking the reader. Close it (or use ``async with``)."""
        if convert.device_kind(address) is not DeviceKind.ACTUATOR:
            raise UsageError(f"only actuator boards stream telemetry; 0x{address:02X} is not one")
        return self._hub.subscribe(address, capacity or self._telemetry_capacity)

    def telemetry_stats(self) -> TelemetryStats:
        """Frames received and lost (sequence numbers), samples lost per board (ticks), drops."""
        return self._hub.stats()

    @property
    def stream_period_ticks(self) -> int:
        """The telemetry period this client configured (0 = off or not configured by it)."""
        return self._hub.period_ticks

    @property
    def latest_tick(self) -> int | None:
        """The newest device tick seen in telemetry or a reply."""
        return self._hub.latest_tick

    # --- watchdogs ------------------------------------------------------------------------------------
    async def keepalive(self, boards: Sequence[int]) -> int:
        """Feed the host watchdog of exactly ``boards`` (one KeepAlive frame); return the device tick."""
        addresses = tuple(boards)
        if addresses:
            self._require_owner("feed watchdogs")
        for board in addresses:
            if convert.device_kind(board) is not DeviceKind.ACTUATOR:
                raise UsageError(f"only actuator boards have a host watchdog; 0x{board:02X} is not one")
        reply = await self._request(lambda seq: KeepAlive(BRIDGE_ADDRESS, seq, addresses), "keep-alive")
        if not isinstance(reply, WriteReply):
            raise WrongDevice(BRIDGE_ADDRESS, f"answered a keep-alive with {type(reply).__name__}")
        return reply.tick

    # --- ownership --------------------------------------------------------------------------------------
    async def claim(
        self,
        boards: Iterable[int],
        owner: str = "this host",
        *,
        lease_s: float | None = None,
        on_lapse: Callable[[Claim], Any] | None = None,
    ) -> None:
        """Hold the boards' control for ``owner``: from now on the client keeps their host watchdogs fed
        (docs/protocol.md, "Ownership"), until :meth:`release`, the end of ``lease_s`` (host seconds; claim
        again to renew; ``on_lapse`` runs when it ends) or the link's end. Refused with
        :class:`bench.client.ownership.BoardHeld` if another owner of this client holds one of them."""
        self._require_owner("hold boards")
        wanted = tuple(boards)
        for board in wanted:
            if convert.device_kind(board) is not DeviceKind.ACTUATOR:
                raise UsageError(f"only actuator boards have a host watchdog; 0x{board:02X} is not one")
        watchdogs = {}
        for board in wanted:
            watchdogs[board] = float((await self.read(board, ["WATCHDOG_MS"]))["WATCHDOG_MS"])
        self._feeder.claim(wanted, owner, watchdogs, lease_s=lease_s, on_lapse=on_lapse)
        await self._feeder.feed(self.latest_tick)
        if self.time_mode is not TimeMode.LOCKSTEP:
            speed = 1.0
            if self.time_mode is TimeMode.ACCELERATED:
                speed = float((await self.read(BRIDGE_ADDRESS, ["SPEED_X100"]))["SPEED_X100"])
            self._feeder.start(speed)

    async def release(self, boards: Iterable[int] | None = None, owner: str = "this host") -> list[int]:
        """Stop holding ``owner``'s boards (None: all of them); they are no longer fed."""
        return self._feeder.release(None if boards is None else tuple(boards), owner)

    @property
    def held_boards(self) -> tuple[int, ...]:
        """The boards this client keeps fed."""
        return self._feeder.held()

    @property
    def commanded_boards(self) -> tuple[int, ...]:
        """The actuator boards this client has written to in this session."""
        return tuple(sorted(self._commanded))

    async def idle_commanded(self) -> list[int]:
        """Put every board this client commanded idle (MODE idle: valves closed), e.g. when the program is
        interrupted, before the watchdog would (which latches WATCHDOG); returns the boards put idle.
        A board that cannot be reached is left to its watchdog."""
        done = []
        for board in self.commanded_boards:
            try:
                await self.write(board, {"MODE": 0})
            except Exception:  # the link is gone: the watchdog puts the board idle instead
                continue
            done.append(board)
        await self._feeder.stop()
        return done

    # --- device time ----------------------------------------------------------------------------------
    async def device_tick(self) -> int:
        """The bridge's TICK register (ticks run so far)."""
        tick = int((await self.read_raw(BRIDGE_ADDRESS, ["TICK"]))["TICK"])
        self._hub.note_tick(tick)
        return tick

    async def set_time_mode(self, mode: TimeMode, speed: float | None = None) -> None:
        """Switch the bridge's device time (real time, accelerated at ``speed``, lockstep)."""
        values: dict[str, float] = {"TIME_MODE": int(mode)}
        if speed is not None:
            values["SPEED_X100"] = speed * 100
        await self.write(BRIDGE_ADDRESS, values)
        self.time_mode = TimeMode(mode)

    async def grant_ticks(self, n: int) -> int:
        """Lockstep: let the device run ``n`` more ticks (adds to its credit); return the device tick
        when the grant was accepted. Grants above 65535 go in several writes.

        With a window above 1 the grants are sent without waiting for their replies (the tick returned is
        then the last one known); :meth:`settle_grants` waits for them, and every later request is served
        after them (the link keeps frames in order)."""
        self._require_owner("grant device time")
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise UsageError(f"grant_ticks needs a positive number of ticks, got {n!r}")
        if self._granted is None:
            state = await self.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
            self._granted = state["TICK"] + state["CREDIT_REMAINING"]
        tick = 0
        async for piece in self._feeder.grants(self._granted, n, self._known_tick, self._wait_progress):
            while piece > 0:  # held boards are fed between the pieces (bench/client/feeding.py)
                chunk = min(piece, CREDIT_CHUNK_MAX)
                if self.window > 1:
                    await self._post_grant(chunk)
                    tick = self._known_tick()
                else:
                    tick = await self.write_raw(BRIDGE_ADDRESS, {"CREDIT_TICKS": chunk})
                self._granted += chunk
                piece -= chunk
        return tick

    async def _post_grant(self, ticks: int) -> None:
        """Send one CREDIT_TICKS write without waiting for its reply (the oldest grants settled first)."""
        while self._grants and (self._grants[0][0].done() or len(self._grants) >= self.window):
            await self._settle_oldest()
        pairs = convert.raw_pairs(BRIDGE_ADDRESS, {"CREDIT_TICKS": ticks})
        writes = tuple((reg.address, raw) for reg, raw in pairs)
        task = await self._require_channel().post(
            lambda seq: WriteRequest(BRIDGE_ADDRESS, seq, writes), f"grant of {ticks} ticks"
        )
        self._grants.append((task, ticks))

    async def _settle_oldest(self) -> None:
        """Wait for the oldest grant in flight; its refusal raises, its loss settles them all."""
        task, ticks = self._grants[0]
        try:
            reply = await task
        except NoAnswer:
            await self._settle_unanswered()
            return
        self._grants.popleft()
        if isinstance(reply, ErrorReply):
            raise _device_error(reply, f"grant of {ticks} ticks")
        if isinstance(reply, WriteReply):
            self._hub.note_tick(reply.tick)

    async def _settle_unanswered(self) -> None:
        """A grant went unanswered: once every grant in flight has ended, the device's TICK +
        CREDIT_REMAINING (every tick it was ever granted) says how many of the unanswered grants' ticks
        never arrived; those are granted again. Grants add up, so which of them was lost does not matter."""
        grants, self._grants = list(self._grants), collections.deque()
        results = await asyncio.gather(*(task for task, _ in grants), return_exceptions=True)
        unanswered = 0
        lost: NoAnswer | None = None
        error: BaseException | None = None
        for (_, ticks), result in zip(grants, results, strict=True):
            if isinstance(result, NoAnswer):
                unanswered += ticks
                lost = lost or result
            elif isinstance(result, ErrorReply):
                error = error or _device_error(result, f"grant of {ticks} ticks")
            elif isinstance(result, BaseException):
                error = error or result
            elif isinstance(result, WriteReply):
                self._hub.note_tick(result.tick)
        if error is not None:
            raise error
        state = await self.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
        missing = (self._granted or 0) - (state["TICK"] + state["CREDIT_REMAINING"])
        if lost is not None and not 0 <= missing <= unanswered:
            raise lost  # more is missing than went unanswered: not a lost grant
        while missing > 0:
            chunk = min(missing, CREDIT_CHUNK_MAX)
            await self.write_raw(BRIDGE_ADDRESS, {"CREDIT_TICKS": chunk})
            missing -= chunk

    async def settle_grants(self) -> None:
        """Wait until every grant sent is answered (or settled); raise the first refusal or loss."""
        while self._grants:
            await self._settle_oldest()

    async def settle_ended_grants(self) -> None:
        """Settle the grants whose exchange has ended, oldest first, without waiting for the others: one
        that went unanswered is granted again. A caller that waits for the device while grants are in
        flight calls this, or a lost grant would leave the device waiting for credit it never gets."""
        while self._grants and self._grants[0][0].done():
            await self._settle_oldest()

    def _known_tick(self) -> int:
        return self._hub.latest_tick or 0

    async def _wait_progress(self, tick: int) -> None:
        if not await self.wait_for_tick(tick, TICK_POLL_MAX_S):
            await self.settle_ended_grants()  # a lost grant granted again, or the device never gets there
            await self.device_tick()

    async def wait_for_tick(self, tick: int, timeout_s: float) -> bool:
        """True once the device is known (telemetry or a reply) to have run ``tick`` ticks; False if that is
        not known within ``timeout_s``. Sends nothing."""
        try:
            await asyncio.wait_for(self._hub.tick_reached(tick), timeout_s)
        except TimeoutError:
            return False
        return True

    async def run_until_tick(self, tick: int, *, poll_s: float = TICK_POLL_S) -> int:
        """Return once the device has run to ``tick`` (TICK >= tick); return the tick reached.

        In lockstep the missing credit is granted first (what is already granted counts); in real time or
        accelerated mode this only waits. Telemetry wakes the wait without polling while it streams; the
        TICK register is read in between as a fallback, ``poll_s`` first, doubling up to 50 ms.
        """
        if not isinstance(tick, int) or tick < 0:
            raise UsageError(f"tick must be a non-negative integer, got {tick!r}")
        await self.settle_grants()
        state = await self.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
        now = state["TICK"]
        self._hub.note_tick(now)
        if now >= tick:
            return now
        if self.time_mode is TimeMode.LOCKSTEP:
            missing = tick - now - state["CREDIT_REMAINING"]
            if missing > 0:
                await self.grant_ticks(missing)
        while True:
            reached = self._hub.tick_reached(tick)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(reached, poll_s)
            now = await self.device_tick()
            if now >= tick:
                return now
            poll_s = min(poll_s * 2, TICK_POLL_MAX_S)

    # --- simulation fixture ---------------------------------------------------------------------------
    async def fixture_present(self) -> bool:
        """True when the simulation fixture answers at its reserved address (never on real hardware)."""
        if self._fixture is None:
            try:
                await self.identify(FIXTURE_ADDRESS)
                self._fixture = True
            except NoAnswer as exc:
                # Silence on a clean link is a bench without the fixture; silence on a link that damages
                # frames says nothing about the fixture, and guessing "absent" would hand the campaign to
                # an operator who is not there instead of naming the link
                if exc.damaged or exc.retries:
                    raise
                self._fixture = False
            except WrongDevice:
                self._fixture = False
            except DeviceError as exc:
                if exc.code not in (ErrorCode.NO_SUCH_BOARD, ErrorCode.BUS_TIMEOUT):
                    raise
                self._fixture = False
        return self._fixture

    async def _fixture_write(self, values: Mapping[str, float]) -> int:
        if not await self.fixture_present():
            raise FixtureAbsent(FIXTURE_ADDRESS)
        return await self.write(FIXTURE_ADDRESS, values)

    async def set_payload_kg(self, board: int, kg: float) -> int:
        """Hang ``kg`` on ``board``'s rod (0 removes it) through the fixture; return the device tick."""
        return await self._fixture_write({"TARGET_BOARD": board, "PAYLOAD_G": kg})

    async def set_clamped(self, board: int, clamped: bool) -> int:
        """Clamp ``board``'s rod where it is, or release it, through the fixture."""
        return await self._fixture_write({"TARGET_BOARD": board, "CLAMP": 1 if clamped else 0})

    async def set_supply_kpa(self, board: int, kpa: float) -> int:
        """Set ``board``'s absolute supply pressure through the fixture."""
        return await self._fixture_write({"TARGET_BOARD": board, "SUPPLY_KPA": kpa})

    async def reset_board(self, board: int) -> int:
        """Power-cycle ``board`` and put its plant back to its construction state through the fixture's
        RESET (registers to their defaults, idle, faults cleared; payload off, rod free): every experiment
        can start from the same state. Returns the device tick."""
        return await self._fixture_write({"TARGET_BOARD": board, "RESET": 1})

    async def mounting(self, board: int) -> Mounting:
        """How ``board``'s cylinder is mounted, as the fixture reports it (the MOUNTING register)."""
        await self._fixture_write({"TARGET_BOARD": board})
        raw = await self.read_raw(FIXTURE_ADDRESS, ("MOUNTING",))
        return Mounting(raw["MOUNTING"])

    async def set_link_faults(self, *, drop_ppm: int = 0, ber_ppm: int = 0, latency_us: int = 0) -> int:
        """Make the emulator's endpoint drop frames, flip bits or add latency (0 = off)."""
        return await self._fixture_write(
            {"LINK_DROP_PPM": drop_ppm, "LINK_BER_PPM": ber_ppm, "LINK_LATENCY_US": latency_us}
        )

    # --- reader callbacks -----------------------------------------------------------------------------
    def _on_data(self, data: bytes) -> None:
        if self._legacy_bytes is not None:
            self._legacy_bytes += data
        for event in self._decoder.feed(data):
            if isinstance(event, Telemetry):
                seq = event.seq
                ticks = sample_ticks(event, self._hub.period_ticks)
                wire = [sample_from_wire(s, t, seq) for s, t in zip(event.samples, ticks, strict=True)]
                self._hub.publish(seq, ticks[-1] if ticks else event.tick, wire)
            elif isinstance(event, FrameError):
                self.frame_errors += 1
            elif self._channel is not None:
                self._channel.deliver(event)

    def _on_lost(self, exc: Exception | None) -> None:
        self._lost = exc
        if self._channel is not None:
            self._channel.fail(exc)
        self._hub.end(exc)

    def _damaged_frames(self) -> int:
        """Frames that arrived damaged (their bytes lost or changed on the way), not intact ones this host
        does not take (an echo of its own requests, another device's traffic)."""
        errors = self._decoder.stats.errors
        return sum(errors[kind] for kind in DAMAGED_FRAME_KINDS)

    @property
    def decoder_stats(self) -> DecoderStats:
        """The protocol decoder's counters (frames_ok, crc_errors, framing_errors)."""
        return self._decoder.stats


class _Receiver:
    """The link listener: hands bytes and the end of the link to the client."""

    def __init__(self, client: BoardClient) -> None:
        self._client = client

    def data_received(self, data: bytes) -> None:
        self._client._on_data(data)

    def link_lost(self, exc: Exception | None) -> None:
        self._client._on_lost(exc)


def _commands(request: Message | None) -> bool:
    """True for a request that only the host holding the port may send (docs/protocol.md, "Ownership")."""
    if isinstance(request, KeepAlive):
        return bool(request.boards)
    return isinstance(request, WriteRequest | SyncWrite | StreamConfig)


def _device_error(reply: ErrorReply, what: str) -> DeviceError:
    code = int(reply.code)
    try:
        code_name = ErrorCode(code).name
    except ValueError:
        code_name = f"ERROR_{code}"
    register = None if reply.register == NO_REGISTER else convert.register_name(reply.board, reply.register)
    if register is None and reply.register != NO_REGISTER:
        register = f"0x{reply.register:02X}"
    return DeviceError(reply.board, code, code_name, register, what)
