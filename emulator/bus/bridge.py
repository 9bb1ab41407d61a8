"""The bridge (communication) board: the host link's frame decoder, the I2C bus to the actuator boards, the
SyncWrite queue, telemetry, and the bridge's own registers. Sans-I/O and synchronous.

Bytes from the host go in through :meth:`Bridge.receive_bytes` (any chunking); every encoded frame for the
host comes out of :meth:`Bridge.take_outgoing`; :meth:`Bridge.tick` runs one device tick. The endpoint and
the device clock (emulator/endpoints, emulator/devicetime) own all I/O and time.

The bridge reaches the devices behind it only through the I2C bus (:mod:`emulator.bus.i2cbus`), in the
transactions of :mod:`protocol.i2c`; it scans the bus once at power-up (an empty write to every actuator
address and the fixture's) and knows nothing else of them. The C bridge (``firmware/app/pn_bridge.c``,
:class:`emulator.cfirmware.bridge.CBridge`) is the same code.

Requests are served as they are decoded, between ticks:

- each board's host watchdog is fed (a FEED transaction) only by valid frames for that board: a request at
  its address, a SyncWrite with an entry for it, a KeepAlive that lists it (retries included; a frame that
  fails to decode feeds nothing, and frames for the bridge or the fixture feed no board), so a board whose
  owner went quiet goes safe while the host goes on talking to another;
- a request whose address and sequence and bytes repeat the last one for that address is a retry: it is
  answered from ``protocol.reply_cache.ReplyCache`` and not applied twice;
- 0x01 (the bridge): Identify, Read, Write of the bridge registers, StreamConfig, KeepAlive;
- 0x7E (the fixture, if present) and 0x08..0x77 (actuator boards): the request's frame body FORWARDed over
  I2C, the device's reply body sent back. An address the scan found nobody at is answered NO_SUCH_BOARD, as
  the I2C NACK of the address byte would be; a device that does not answer gives BUS_TIMEOUT. Bus timing
  (protocol/i2c.py, modelled by :mod:`emulator.bus.i2cbus`): the master retries a NACKed address and reads
  a busy answer again for ANSWER_TIMEOUT_US (less than one tick), between two ticks, so the NACK reply is
  ready before the next tick runs and costs no device tick (in lockstep the host gets it without granting
  credit), and a board's answer later than that is a BUS_TIMEOUT;
- 0x00 (general call): SyncWrite. Checked as a whole on arrival (CHECK transactions) against each device's
  current state (any refused entry refuses the frame: ErrorReply with the entry's board; QUEUE_FULL beyond
  SYNC_QUEUE_DEPTH pending; TOO_LATE for 0 < at_tick < TICK), then queued and acknowledged with WriteReply.
  At the start of the tick that runs while TICK == at_tick (at_tick 0: the next tick), before the boards'
  control step, each device's entries are applied atomically (APPLY), in arrival order; a device that
  refuses them then (its state changed meanwhile) leaves its registers untouched and counts SYNC_FAILED;
- undecodable frames: counted (CRC_ERRORS, FRAMING_ERRORS); intact frames with a bad field get the
  ErrorReply ``FrameError.reply_code`` names, corrupted ones no reply. The decoder resynchronises on the next
  0x00, so garbage never costs more than the frame it hits.

A tick: due SyncWrites applied, then the TICK general call (every board runs its control step), then, every
TELEMETRY_PERIOD ticks (StreamConfig), one SAMPLE read per streamed board (in address order, whichever
order StreamConfig lists them in; an empty list streams every board), up to MAX_TELEMETRY_SAMPLES per
frame, several frames per tick if needed, or whole ticks batched into one frame when the host asks for it
(TELEMETRY_BATCH: :mod:`emulator.bus.telemetry_frames`); the frames' seq counts telemetry frames, their
tick is the index of the tick of their first sample.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from emulator.bus.i2cbus import BusView, I2CBus
from emulator.bus.telemetry_frames import TelemetryPacker
from emulator.firmware.registers import RegisterFile
from protocol import cobs, i2c
from protocol.codec import DELIMITER, Decoder, FrameError, encode, encode_body, encode_frame
from protocol.constants import (
    ACTUATOR_ADDRESS_MAX,
    ACTUATOR_ADDRESS_MIN,
    BOARD_SAMPLE_SIZE,
    BRIDGE_ADDRESS,
    CRC_RESIDUE,
    FIXTURE_ADDRESS,
    GENERAL_CALL_ADDRESS,
    IMMEDIATE_TICK,
    MIN_BODY,
    NO_REGISTER,
    REQUEST_TYPES,
    SEQUENCE_MODULUS,
    SYNC_QUEUE_DEPTH,
    TICK_PERIOD_S,
    DeviceKind,
    ErrorCode,
    FirmwareTarget,
    MessageType,
    TimeMode,
)
from protocol.crc import crc_register
from protocol.firmware import BOARD_ID_BASE, BRIDGE_CAPABILITIES
from protocol.i2c import Command
from protocol.messages import (
    ErrorReply,
    IdentifyRequest,
    KeepAlive,
    Message,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name, device_kind_for_address
from protocol.reply_cache import ReplyCache

__all__ = ["BRIDGE_CAPABILITIES", "Bridge"]

_KIND = DeviceKind.BRIDGE


def _address(name: str) -> int:
    return by_name(name, _KIND).address


R_TICK = _address("TICK")
R_FRAMES_IN = _address("FRAMES_IN")
R_FRAMES_OUT = _address("FRAMES_OUT")
R_CRC_ERRORS = _address("CRC_ERRORS")
R_FRAMING_ERRORS = _address("FRAMING_ERRORS")
R_TELEMETRY_DROPPED = _address("TELEMETRY_DROPPED")
R_SYNC_FAILED = _address("SYNC_FAILED")
R_WRITES_SERVED = _address("WRITES_SERVED")
R_RETRIES_ANSWERED = _address("RETRIES_ANSWERED")
R_TELEMETRY_PERIOD = _address("TELEMETRY_PERIOD")
R_BAUD = _address("BAUD")
R_TIME_MODE = _address("TIME_MODE")
R_SPEED_X100 = _address("SPEED_X100")
R_CREDIT_TICKS = _address("CREDIT_TICKS")
R_CREDIT_REMAINING = _address("CREDIT_REMAINING")
R_TELEMETRY_BATCH = _address("TELEMETRY_BATCH")

_SPEED_SCALE = by_name("SPEED_X100", _KIND).scale
_SPEED_MIN = by_name("SPEED_X100", _KIND).minimum
_SPEED_MAX = by_name("SPEED_X100", _KIND).maximum
_U32_MASK = 0xFFFF_FFFF
_U32 = struct.Struct(">I")
_US_PER_TICK = TICK_PERIOD_S * 1e6
_SAMPLE_ANSWER = 1 + BOARD_SAMPLE_SIZE
if i2c.ANSWER_TIMEOUT_US >= _US_PER_TICK:
    raise ImportError("the NO_SUCH_BOARD model assumes the I2C answer timeout is shorter than one tick")


@dataclass(frozen=True, slots=True)
class _Scheduled:
    """One accepted SyncWrite: due tick, arrival order, per-device write lists."""

    due_tick: int
    order: int
    writes: tuple[tuple[int, tuple[tuple[int, int], ...]], ...]


class Bridge(BusView):
    """The bridge board in front of the devices on ``bus`` (see the module doc).

    ``baud`` is shown in the BAUD register; ``time_mode`` / ``speed_factor`` are the initial TIME_MODE /
    SPEED_X100.
    """

    def __init__(
        self,
        bus: I2CBus,
        *,
        baud: int | None = None,
        time_mode: int = TimeMode.REALTIME,
        speed_factor: float = 1.0,
        build: int = 0,
    ) -> None:
        self.bus = bus
        transfer = bus.transfer
        # the bus scan at power-up: who acknowledges an empty write
        self._boards = tuple(
            a for a in range(ACTUATOR_ADDRESS_MIN, ACTUATOR_ADDRESS_MAX + 1) if transfer(a, b"") is not None
        )
        self._board_set = frozenset(self._boards)
        fixture = (FIXTURE_ADDRESS,) if transfer(FIXTURE_ADDRESS, b"") is not None else ()
        self._devices = frozenset((*self._boards, *fixture))
        self.regs = RegisterFile(_KIND)
        self.regs.set_identity(
            BOARD_ID_BASE + BRIDGE_ADDRESS, BRIDGE_CAPABILITIES, FirmwareTarget.PYTHON, build
        )
        self._decoder = Decoder(accept=REQUEST_TYPES)
        self._cache: ReplyCache[bytes] = ReplyCache()
        self._outgoing: list[bytes] = []
        self._queue: list[_Scheduled] = []
        self._arrivals = 0
        self._stream_period = 0
        self._stream_boards: tuple[int, ...] = self._boards
        self._telemetry_seq = 0
        self._packer = TelemetryPacker()
        self._tick = 0
        self._credit = 0
        self.frames_in = 0
        self.frames_out = 0
        self.telemetry_dropped = 0
        self.sync_failed = 0
        self.writes_served = 0
        self.retries_answered = 0
        if baud is not None:
            self.set_baud(baud)
        self.set_time_mode(time_mode, speed_factor)

    # -- device time ------------------------------------------------------------------------------------
    @property
    def tick_count(self) -> int:
        """Ticks run so far (the TICK register, unwrapped)."""
        return self._tick

    @property
    def time_mode(self) -> int:
        """TIME_MODE: 0 real time, 1 accelerated, 2 lockstep (the host may change it at any time)."""
        return self.regs.raw(R_TIME_MODE)

    @property
    def speed_factor(self) -> float:
        """Speed factor of accelerated mode (SPEED_X100 / 100); 1.0 in real time."""
        if self.time_mode == TimeMode.REALTIME:
            return 1.0
        return self.regs.raw(R_SPEED_X100) * _SPEED_SCALE

    def set_time_mode(self, mode: int, speed_factor: float = 1.0) -> None:
        """Set TIME_MODE and SPEED_X100 (the command line's initial device time); refuses bad values."""
        mode = TimeMode(mode)
        speed_raw = round(speed_factor / _SPEED_SCALE)
        if not _SPEED_MIN <= speed_raw <= _SPEED_MAX:
            low, high = _SPEED_MIN * _SPEED_SCALE, _SPEED_MAX * _SPEED_SCALE
            raise ValueError(f"speed factor {speed_factor} outside [{low}, {high}]")
        self.regs.set_raw(R_TIME_MODE, int(mode))
        self.regs.set_raw(R_SPEED_X100, speed_raw)

    def set_baud(self, baud: int) -> None:
        """The link's bit rate, shown in the read-only BAUD register."""
        self.regs.set_raw(R_BAUD, baud)

    @property
    def credit(self) -> int:
        """Lockstep ticks granted (CREDIT_TICKS) and not yet run."""
        return self._credit

    def take_credit(self) -> bool:
        """Lockstep: if the host has granted a tick, consume it and return True."""
        if self._credit > 0:
            self._credit -= 1
            return True
        return False

    def set_tick_lateness(self, last_us: int, max_us: int) -> None:
        """The clock's lateness of the last tick and its maximum (us) to every board (a LATENESS general
        call); in real time, a tick more than one period late latches the boards' OVERRUN warning."""
        overrun = self.time_mode == TimeMode.REALTIME and last_us > _US_PER_TICK
        self.bus.general_call(i2c.lateness_call(last_us, max_us, overrun))

    # -- the host link ------------------------------------------------------------------------------------
    def receive_bytes(self, data: bytes) -> None:
        """Bytes from the host, in any chunking: decode, serve every complete request."""
        for event in self._decoder.feed(data):
            if isinstance(event, FrameError):
                code = event.reply_code
                if code is not None and event.address is not None and event.seq is not None:
                    self._send(ErrorReply(event.address, event.seq, code))
                continue
            self.frames_in += 1
            self._feed_watchdogs(event)
            if isinstance(event, IdentifyRequest) and event.address == BRIDGE_ADDRESS:
                # A host (re)starting a session identifies the bridge first: the broadcast address has no
                # harmless request of its own, so its retry cache is cleared here, lest the new session's
                # first SyncWrite match the old session's last one and be skipped as a retry.
                self._cache.forget(GENERAL_CALL_ADDRESS)
            cached = self._cache.lookup(event)
            if cached is not None:
                self.retries_answered += 1
                self._outgoing.append(cached)
                continue
            if isinstance(event, WriteRequest | SyncWrite):
                self.writes_served += 1
            frame = self._serve(event)
            self._cache.store(event, frame)
            self._outgoing.append(frame)

    def _feed(self, address: int) -> None:
        self.bus.transfer(address, i2c.FEED_WRITE)

    def _feed_watchdogs(self, request: Message) -> None:
        """Feed the watchdog of each board ``request`` is for (see the module doc)."""
        boards = self._board_set
        if request.address in boards:
            self._feed(request.address)
        elif isinstance(request, SyncWrite):
            for address in dict.fromkeys(entry.board for entry in request.writes):
                if address in boards:
                    self._feed(address)
        elif isinstance(request, KeepAlive) and request.address == BRIDGE_ADDRESS:
            listed = request.boards
            if len(set(listed)) == len(listed) and all(a in boards for a in listed):
                for address in listed:
                    self._feed(address)

    def take_outgoing(self) -> list[bytes]:
        """Encoded frames for the host since the last call (replies and telemetry, in order)."""
        frames = self._outgoing
        if not frames:
            return frames
        self._outgoing = []
        self.frames_out += len(frames)
        return frames

    def note_telemetry_dropped(self, n: int) -> None:
        """The endpoint could not deliver ``n`` telemetry frames (TELEMETRY_DROPPED)."""
        self.telemetry_dropped += n

    @property
    def link_faults(self) -> tuple[int, int, int]:
        """(drop_ppm, ber_ppm, latency_us) from the fixture registers ((0, 0, 0) without a fixture)."""
        fixture = self.bus.fixture
        return (0, 0, 0) if fixture is None else fixture.link_faults

    def _send(self, message: Message) -> None:
        self._outgoing.append(encode(message))

    def _serve(self, request: Message) -> bytes:
        """The encoded reply to one request."""
        address = request.address
        if isinstance(request, SyncWrite):
            return encode(self._accept_sync(request))
        if address == BRIDGE_ADDRESS:
            return encode(self._serve_bridge(request))
        if address in self._devices:
            return self._forward(request)
        return encode(ErrorReply(address, request.seq, ErrorCode.NO_SUCH_BOARD))

    def _forward(self, request: Message) -> bytes:
        """A request FORWARDed to its device, and the device's reply body framed for the host."""
        address, seq = request.address, request.seq
        raw = self.bus.transfer(address, i2c.forward(encode_body(request)))
        if raw is None:
            return encode(ErrorReply(address, seq, ErrorCode.NO_SUCH_BOARD))
        body = i2c.answer_data(raw)
        if len(body) < MIN_BODY or crc_register(body) != CRC_RESIDUE:
            return encode(ErrorReply(address, seq, ErrorCode.BUS_TIMEOUT))  # nothing trustworthy came back
        return cobs.encode(body) + DELIMITER

    # -- the bridge's own registers ------------------------------------------------------------------------
    def _serve_bridge(self, request: Message) -> Message:
        seq = request.seq
        if isinstance(request, IdentifyRequest):
            return self.regs.identify_reply(BRIDGE_ADDRESS, seq)
        if isinstance(request, ReadRequest):
            issue = self.regs.check_read(request.registers)
            if issue is not None:
                return ErrorReply(BRIDGE_ADDRESS, seq, issue[0], issue[1])
            self._refresh_registers()
            return ReadReply(BRIDGE_ADDRESS, seq, self.regs.read(request.registers))
        if isinstance(request, WriteRequest):
            issue = self.regs.check_write(request.writes, idle=True)
            if issue is not None:
                return ErrorReply(BRIDGE_ADDRESS, seq, issue[0], issue[1])
            for register, value in request.writes:
                if register == R_CREDIT_TICKS:
                    self._credit = min(self._credit + value, _U32_MASK)
                else:
                    self.regs.apply(((register, value),))
                    if register == R_TELEMETRY_PERIOD:
                        self._send_held_telemetry()
                        self._stream_period = value
                    elif register == R_TELEMETRY_BATCH:
                        self._send_held_telemetry()
                        self._packer.batch = value
            return WriteReply(BRIDGE_ADDRESS, seq, self._tick & _U32_MASK)
        if isinstance(request, StreamConfig):
            return self._configure_stream(request)
        if isinstance(request, KeepAlive):
            return self._keep_alive(request)
        return ErrorReply(BRIDGE_ADDRESS, seq, ErrorCode.UNKNOWN_MESSAGE)

    def _listed_boards_issue(self, seq: int, boards: Sequence[int]) -> ErrorReply | None:
        """NO_SUCH_BOARD / BAD_VALUE naming the first absent or repeated board of a list, else None."""
        seen: set[int] = set()
        for address in boards:
            if address not in self._board_set:
                return ErrorReply(BRIDGE_ADDRESS, seq, ErrorCode.NO_SUCH_BOARD, board=address)
            if address in seen:
                return ErrorReply(BRIDGE_ADDRESS, seq, ErrorCode.BAD_VALUE, board=address)
            seen.add(address)
        return None

    def _keep_alive(self, request: KeepAlive) -> Message:
        """Answer a KeepAlive (its boards were fed on arrival, or none if one is absent or repeated)."""
        issue = self._listed_boards_issue(request.seq, request.boards)
        return issue if issue is not None else WriteReply(BRIDGE_ADDRESS, request.seq, self._tick & _U32_MASK)

    def _refresh_registers(self) -> None:
        regs = self.regs
        regs.set_raw(R_TICK, self._tick & _U32_MASK)
        regs.set_raw(R_FRAMES_IN, self.frames_in & _U32_MASK)
        regs.set_raw(R_FRAMES_OUT, (self.frames_out + len(self._outgoing)) & _U32_MASK)
        regs.set_raw(R_CRC_ERRORS, self._decoder.crc_errors & _U32_MASK)
        regs.set_raw(R_WRITES_SERVED, self.writes_served & _U32_MASK)
        regs.set_raw(R_RETRIES_ANSWERED, self.retries_answered & _U32_MASK)
        regs.set_raw(R_FRAMING_ERRORS, self._decoder.framing_errors & _U32_MASK)
        regs.set_raw(R_TELEMETRY_DROPPED, self.telemetry_dropped & _U32_MASK)
        regs.set_raw(R_SYNC_FAILED, self.sync_failed & _U32_MASK)
        regs.set_raw(R_CREDIT_REMAINING, self._credit)

    def read_register(self, name: str) -> int:
        """A bridge register's raw value now, by name (for the endpoint, tests and logs)."""
        self._refresh_registers()
        return self.regs.raw_by_name(name)

    def _configure_stream(self, request: StreamConfig) -> Message:
        issue = self._listed_boards_issue(request.seq, request.boards)
        if issue is not None:
            return issue
        self._send_held_telemetry()
        # ascending, whatever the host listed: a host reads a frame's ticks from that order (sample_ticks)
        self._stream_boards = tuple(sorted(request.boards)) if request.boards else self._boards
        self._stream_period = request.period_ticks
        self.regs.apply(((R_TELEMETRY_PERIOD, request.period_ticks),))
        return WriteReply(BRIDGE_ADDRESS, request.seq, self._tick & _U32_MASK)

    # -- SyncWrite ------------------------------------------------------------------------------------------
    def _accept_sync(self, request: SyncWrite) -> Message:
        seq = request.seq
        at_tick = request.at_tick
        if at_tick != IMMEDIATE_TICK and at_tick < self._tick:
            return ErrorReply(GENERAL_CALL_ADDRESS, seq, ErrorCode.TOO_LATE)
        if len(self._queue) >= SYNC_QUEUE_DEPTH:
            return ErrorReply(GENERAL_CALL_ADDRESS, seq, ErrorCode.QUEUE_FULL)
        grouped: dict[int, list[tuple[int, int]]] = {}
        for board, register, value in request.writes:
            grouped.setdefault(board, []).append((register, value))
        writes = []
        for address, pairs in grouped.items():
            if address not in self._devices:
                code = ErrorCode.NO_SUCH_BOARD if address != BRIDGE_ADDRESS else ErrorCode.BAD_VALUE
                return ErrorReply(GENERAL_CALL_ADDRESS, seq, code, board=address)
            issue = self._pairs(Command.CHECK, address, pairs)
            if issue is not None:
                return ErrorReply(GENERAL_CALL_ADDRESS, seq, issue[0], issue[1], board=address)
            writes.append((address, tuple(pairs)))
        due = self._tick if at_tick == IMMEDIATE_TICK else at_tick
        self._queue.append(_Scheduled(due, self._arrivals, tuple(writes)))
        self._arrivals += 1
        self._queue.sort(key=lambda s: (s.due_tick, s.order))
        return WriteReply(GENERAL_CALL_ADDRESS, seq, self._tick & _U32_MASK)

    def _pairs(
        self, command: Command, address: int, pairs: Sequence[tuple[int, int]]
    ) -> tuple[int, int] | None:
        """CHECK or APPLY ``pairs`` on the device at ``address``: its refusal (code, register), or None."""
        kind = device_kind_for_address(address)
        raw = self.bus.transfer(address, i2c.pack_pairs(command, kind, pairs))
        if raw is None:
            return int(ErrorCode.NO_SUCH_BOARD), NO_REGISTER
        if raw[:1] != bytes((i2c.WRITE_RESULT_SIZE,)):
            return int(ErrorCode.BUS_TIMEOUT), NO_REGISTER
        return i2c.read_write_result(raw)

    def _apply_due_syncs(self) -> None:
        queue = self._queue
        while queue and queue[0].due_tick <= self._tick:
            scheduled = queue.pop(0)
            for address, pairs in scheduled.writes:
                if self._pairs(Command.APPLY, address, pairs) is not None:
                    self.sync_failed += 1

    @property
    def pending_syncs(self) -> int:
        """SyncWrites accepted and not yet applied."""
        return len(self._queue)

    # -- the tick -------------------------------------------------------------------------------------------
    def tick(self) -> None:
        """One device tick: due SyncWrites, every board's control step, telemetry when the period is due."""
        if self._queue and self._queue[0].due_tick <= self._tick:
            self._apply_due_syncs()
        self.bus.general_call(i2c.TICK_CALL)
        period = self._stream_period
        if period and self._tick % period == 0 and self._stream_boards:
            self._gather_telemetry()
        if self._packer.holding and self._credit == 0 and self.time_mode == TimeMode.LOCKSTEP:
            self._send_held_telemetry()  # the last granted tick: the host waits for what it holds
        self._tick += 1

    def _gather_telemetry(self) -> None:
        transfer = self.bus.transfer
        samples: list[bytes | None] = []
        for address in self._stream_boards:
            raw = transfer(address, i2c.SAMPLE_WRITE)
            ok = raw is not None and len(raw) == _SAMPLE_ANSWER and raw[0] == BOARD_SAMPLE_SIZE
            samples.append(raw[1:] if ok else None)  # type: ignore[index]  # a silent board: a gap on the host
        self._send_telemetry(self._packer.add_tick(self._tick, samples))

    def _send_held_telemetry(self) -> None:
        self._send_telemetry(self._packer.flush())

    def _send_telemetry(self, frames: list[tuple[int, bytes]]) -> None:
        for tick, samples in frames:
            payload = _U32.pack(tick & _U32_MASK) + samples
            frame = encode_frame(BRIDGE_ADDRESS, MessageType.TELEMETRY, self._telemetry_seq, payload)
            self._outgoing.append(frame)
            self._telemetry_seq = (self._telemetry_seq + 1) % SEQUENCE_MODULUS

    def safe_shutdown(self) -> None:
        """Close every valve: all boards to idle (a STOP general call), queued SyncWrites dropped."""
        self._queue.clear()
        self.bus.general_call(i2c.STOP_CALL)

    def board_addresses(self) -> Sequence[int]:
        """Addresses of the actuator boards the bus scan found, ascending."""
        return self._boards
