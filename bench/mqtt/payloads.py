"""JSON payloads of the topic tree (encoders for the bench, decoders for subscribers and tests).

Every JSON payload is one object with ``"schema": "pneumo/v1"`` and ``"bench": <bench id>``; board-level
payloads add ``"board": "0x10"``. Compact separators, UTF-8, no NaN/Infinity (they are not JSON). The
layouts are documented with examples in docs/mqtt.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

from bench.mqtt.topics import format_board, parse_board
from bench.records import EVENT_FIELDS, SAMPLE_FIELDS, FieldType, RunEvent, TelemetrySample, descriptor

PAYLOAD_SCHEMA: str = "pneumo/v1"
"""Written into every JSON payload as ``"schema"`` so a stored message still says what it is."""

DESCRIPTOR_KEY: Final = "descriptor"
"""The key of the record stream's descriptor in its retained payload."""

BATCH_KEY: Final = "board"
"""The sample field every sample of a batch shares: it is in the batch's envelope, not in each sample."""
_KEYED: Final = tuple((i, f.name) for i, f in enumerate(SAMPLE_FIELDS) if f.name != BATCH_KEY)
SAMPLE_KEYS: Final[tuple[str, ...]] = tuple(name for _, name in _KEYED)
"""Keys of one telemetry sample in a batch: every field of :data:`bench.records.SAMPLE_FIELDS` but the
board (which the batch names once)."""
EVENT_KEYS: Final[tuple[str, ...]] = tuple(f.name for f in EVENT_FIELDS)
"""Keys of an event payload besides the envelope: :data:`bench.records.EVENT_FIELDS`."""


class PayloadError(ValueError):
    """A payload that is not valid JSON of the expected layout; the message names the key that is wrong."""


@dataclass(frozen=True, slots=True)
class TelemetryBatch:
    """One telemetry message. ``batch_seq`` counts the board's batches from 0 for one publisher, so a gap
    in it is a batch lost on the MQTT side; ``lost_samples`` is the number of samples the SERIAL link lost
    just before this batch's samples (counted by the client from the stream sequence numbers)."""

    bench: str
    board: int
    batch_seq: int
    lost_samples: int
    samples: tuple[TelemetrySample, ...]


def dumps(obj: Mapping[str, Any]) -> bytes:
    """Compact UTF-8 JSON; non-finite floats are refused (ValueError), never sent as invalid JSON."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=False).encode()


def _envelope(bench: str, board: int | None = None) -> dict[str, Any]:
    env: dict[str, Any] = {"schema": PAYLOAD_SCHEMA, "bench": bench}
    if board is not None:
        env["board"] = format_board(board)
    return env


# -- encoders ---------------------------------------------------------------------------------------------


def sample_payload(sample: TelemetrySample) -> dict[str, Any]:
    """One sample as a batch carries it: ``{key: value}`` for :data:`SAMPLE_KEYS`."""
    return {name: sample[i] for i, name in _KEYED}


def encode_telemetry(batch: TelemetryBatch) -> bytes:
    """``{"schema", "bench", "board", "batch_seq", "lost_samples", "first_tick", "last_tick", "count",
    "samples": [{key: value for SAMPLE_KEYS}, ...]}``"""
    if not batch.samples:
        raise ValueError("a telemetry batch needs at least one sample")
    body = _envelope(batch.bench, batch.board)
    body["batch_seq"] = batch.batch_seq
    body["lost_samples"] = batch.lost_samples
    body["first_tick"] = batch.samples[0].tick
    body["last_tick"] = batch.samples[-1].tick
    body["count"] = len(batch.samples)
    body["samples"] = [sample_payload(sample) for sample in batch.samples]
    return dumps(body)


def encode_event(bench: str, event: RunEvent) -> bytes:
    """``{"schema", "bench", key: value for EVENT_KEYS}``; ``time`` is host Unix time in seconds, ``boards``
    are ``"0x10"`` strings as in the topics."""
    body = _envelope(bench)
    values = event._asdict()
    values["boards"] = [format_board(b) for b in event.boards]
    body.update(_merge({}, values, "event"))
    return dumps(body)


def encode_meta(bench: str, board: int, meta: Mapping[str, Any]) -> bytes:
    """Retained board metadata: ``{"schema", "bench", "board", ...meta}`` (identity, firmware, registers at
    start, package version, host - whatever the bench knows; keys of ``meta`` must not clash with the
    envelope)."""
    return dumps(_merge(_envelope(bench, board), meta, "meta"))


def encode_descriptor(bench: str) -> bytes:
    """The record stream's descriptor, retained before the bench's first batch: ``{"schema", "bench",
    "descriptor": {"schema": "pneumo-records/1", "sample": [{"name", "type", "unit", "doc", "live"}, ...],
    "stored_sample", "gap", "event"}}`` (:func:`bench.records.descriptor`): the fields, units and types of
    the telemetry samples, so a subscriber builds its columns from it."""
    body = _envelope(bench)
    body[DESCRIPTOR_KEY] = descriptor()
    return dumps(body)


def encode_state(bench: str, board: int, state: Mapping[str, Any]) -> bytes:
    """Retained board state: ``{"schema", "bench", "board", "mode", "mode_code", "commands_enabled",
    "time", ...}``."""
    return dumps(_merge(_envelope(bench, board), state, "state"))


def encode_stats(bench: str, stats: Mapping[str, Any]) -> bytes:
    """Retained publisher counters: ``{"schema", "bench", "connected", "published", "dropped_batches",
    "dropped_samples", "dropped_other", "superseded", "queued", "reconnects", "time"}``."""
    return dumps(_merge(_envelope(bench), stats, "stats"))


def encode_reply(
    bench: str,
    board: int,
    command: str,
    correlation_id: str | None,
    *,
    applied: Mapping[str, Any] | None = None,
    error: Mapping[str, Any] | None = None,
) -> bytes:
    """``{"schema", "bench", "board", "command", "id", "ok": true, "applied": {REGISTER: value}}`` or
    ``{..., "ok": false, "error": {"code", "message", "register"}}``."""
    if (applied is None) == (error is None):
        raise ValueError("a reply carries either what was applied or an error, not both or neither")
    body = _envelope(bench, board)
    body.update(command=command, id=correlation_id, ok=error is None)
    if error is None:
        body["applied"] = dict(applied or {})
    else:
        body["error"] = dict(error)
    return dumps(body)


def _merge(envelope: dict[str, Any], extra: Mapping[str, Any], what: str) -> dict[str, Any]:
    clash = sorted(set(envelope) & set(extra))
    if clash:
        raise ValueError(f"{what} keys {clash} clash with the payload envelope")
    envelope.update(extra)
    return envelope


# -- decoders ---------------------------------------------------------------------------------------------


def loads_object(payload: bytes | bytearray | str) -> dict[str, Any]:
    """Parse a JSON object; :class:`PayloadError` if it is not UTF-8 JSON or not an object."""
    try:
        text = payload.decode() if isinstance(payload, bytes | bytearray) else payload
        value = json.loads(text, parse_constant=_refuse_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PayloadError(f"payload is not UTF-8 JSON: {exc}") from None
    if not isinstance(value, dict):
        raise PayloadError(f"payload is JSON {type(value).__name__}, expected an object")
    return value


def _refuse_constant(name: str) -> Any:
    raise PayloadError(f"payload contains {name}, which is not JSON")


def decode_telemetry(payload: bytes | bytearray | str) -> TelemetryBatch:
    """The inverse of :func:`encode_telemetry`, checking the schema and every sample's keys and types."""
    body = loads_object(payload)
    if body.get("schema") != PAYLOAD_SCHEMA:
        raise PayloadError(f"schema is {body.get('schema')!r}, expected {PAYLOAD_SCHEMA!r}")
    bench = _typed(body, "bench", str)
    board = parse_board(_typed(body, "board", str))
    batch_seq = _typed(body, "batch_seq", int)
    lost = _typed(body, "lost_samples", int)
    raw_samples = _typed(body, "samples", list)
    rows = []
    for index, raw in enumerate(raw_samples):
        if not isinstance(raw, dict) or set(raw) != set(SAMPLE_KEYS):
            raise PayloadError(f"samples[{index}] must be an object with keys {', '.join(SAMPLE_KEYS)}")
        for f in SAMPLE_FIELDS:
            if f.name == BATCH_KEY:
                continue
            value = raw[f.name]
            if value is None and f.nullable:
                continue
            if f.type is FieldType.INT and not _is_int(value):
                raise PayloadError(f"samples[{index}].{f.name} must be an integer")
            if f.type is FieldType.FLOAT and not _is_number(value):
                raise PayloadError(f"samples[{index}].{f.name} must be a number")
        rows.append(TelemetrySample(**{BATCH_KEY: board}, **raw))
    if _typed(body, "count", int) != len(rows):
        raise PayloadError(f"count is {body['count']} but the batch holds {len(rows)} samples")
    return TelemetryBatch(bench, board, batch_seq, lost, tuple(rows))


def _typed(body: Mapping[str, Any], key: str, kind: type) -> Any:
    if key not in body:
        raise PayloadError(f"key {key!r} is missing")
    value = body[key]
    ok = _is_int(value) if kind is int else isinstance(value, kind)
    if not ok:
        raise PayloadError(f"key {key!r} must be {kind.__name__}, got {type(value).__name__}")
    return value


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return (_is_int(value) or isinstance(value, float)) and math.isfinite(value)
