"""The record stream's one specification: a telemetry sample, a gap in the samples, a run event.

Each record's fields are declared once, here, with their name, type, unit and meaning; every stream begins
with the :func:`descriptor` they make (the run database keeps it, MQTT retains it, the dashboard sends it in
its welcome). The run database's tables (``bench/store/schema.py``), the CSV export's headers, the MQTT JSON
keys (``bench/mqtt/payloads.py``), the dashboard's rows, buckets and page, the runs viewer, RunData and a
sweep's traces are built from these declarations: adding a field is one entry in one of the tuples below
(docs/architecture.md, "Add a sample field"). A sample field also says how the host computes it from the
wire board-sample (:class:`protocol.messages.BoardSample`, its frame's tick and sequence number) and how a
live plot reduces it to a bucket of pixels.

The records are named tuples: immutable, and about four times cheaper to create than frozen dataclasses,
which matters at thousands of samples per second in lockstep. This module is a leaf: it imports only
``protocol``.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Final

from protocol.messages import BoardSample
from protocol.values import force_count_to_n, position_counts_to_mm, telemetry_setpoint


class FieldType(StrEnum):
    """What a record field holds (the SQL and JSON types follow from it)."""

    INT = "int"
    FLOAT = "float"
    TEXT = "text"
    JSON = "json"
    """A list or an object, stored as JSON text."""


SQL_TYPES: Final[dict[FieldType, str]] = {
    FieldType.INT: "INTEGER",
    FieldType.FLOAT: "REAL",
    FieldType.TEXT: "TEXT",
    FieldType.JSON: "TEXT",
}

WireSource = Callable[[BoardSample, int, int], Any]
"""How the host computes a sample field from (board-sample, frame tick, frame sequence number)."""


@dataclass(frozen=True, slots=True)
class RecordField:
    """One field of a record: its name (also the SQL column, CSV column and JSON key), type, unit and doc;
    ``nullable`` fields may be missing (None); ``source`` computes a sample field from the wire; ``live``
    says how the dashboard's live plot reduces a sample field to one bucket of pixels
    (:data:`LIVE_REDUCTIONS`)."""

    name: str
    type: FieldType
    unit: str
    doc: str
    nullable: bool = False
    source: WireSource | None = None
    live: str = "minmax"

    def describe(self, live: bool = True) -> dict[str, str]:
        """The field as the stream's descriptor publishes it (JSON); ``live`` only for a sample's fields."""
        out = {"name": self.name, "type": str(self.type), "unit": self.unit, "doc": self.doc}
        if live:
            out["live"] = self.live
        return out


LIVE_MINMAX: Final = "minmax"
"""A bucket keeps the field's minimum and maximum (a trace: a peak narrower than a pixel still shows)."""
LIVE_LAST: Final = "last"
"""A bucket keeps the field's last value (a step signal: a setpoint, a mode, status bits)."""
LIVE_NONE: Final = ""
"""Not sent live (the board and tick, which key the row, and the frame sequence number)."""
LIVE_REDUCTIONS: Final = (LIVE_MINMAX, LIVE_LAST, LIVE_NONE)


INT, FLOAT, TEXT, JSON = FieldType.INT, FieldType.FLOAT, FieldType.TEXT, FieldType.JSON

SAMPLE_FIELDS: Final[tuple[RecordField, ...]] = (
    RecordField(
        "board",
        INT,
        "address",
        "I2C address of the board.",
        source=lambda s, tick, seq: s.board,
        live=LIVE_NONE,
    ),
    RecordField(
        "tick",
        INT,
        "ticks",
        "Device tick the sample was taken at, the time base (one tick per Ts = 0.01 s).",
        source=lambda s, tick, seq: tick,
        live=LIVE_NONE,
    ),
    RecordField(
        "position_mm",
        FLOAT,
        "mm",
        "Encoder position.",
        source=lambda s, tick, seq: position_counts_to_mm(s.position_counts),
    ),
    RecordField(
        "force_n",
        FLOAT,
        "N",
        "Force from the ADC count by eq (40).",
        source=lambda s, tick, seq: force_count_to_n(s.force_count),
    ),
    RecordField("pwm", INT, "PWM", "Duty sent to the valves, -255..255.", source=lambda s, tick, seq: s.pwm),
    RecordField(
        "setpoint",
        FLOAT,
        "mode's unit",
        "Active setpoint in the unit of the sample's mode (docs/protocol.md, telemetry).",
        source=lambda s, tick, seq: telemetry_setpoint(s.mode, s.setpoint),
        live=LIVE_LAST,
    ),
    RecordField("mode", INT, "enum", "MODE code.", source=lambda s, tick, seq: s.mode, live=LIVE_LAST),
    RecordField(
        "status", INT, "bits", "STATUS bits (live).", source=lambda s, tick, seq: s.status, live=LIVE_LAST
    ),
    RecordField(
        "faults", INT, "bits", "FAULTS bits (latched).", source=lambda s, tick, seq: s.faults, live=LIVE_LAST
    ),
    RecordField(
        "seq",
        INT,
        "frame",
        "Sequence number of the telemetry frame that carried the sample (u8, wraps).",
        source=lambda s, tick, seq: seq,
        live=LIVE_NONE,
    ),
)
"""A telemetry sample: one board's state at one device tick."""

TIME_FIELD: Final = RecordField(
    "time_s",
    FLOAT,
    "s",
    "Device time from the run's start, (tick - start_tick) * tick_s of the run; computed by the store.",
    live=LIVE_NONE,
)
"""The one field a stored sample has beyond the stream's: its run's device time, right after its tick."""


def _stored(fields: Sequence[RecordField]) -> tuple[RecordField, ...]:
    names = [f.name for f in fields]
    at = names.index("tick") + 1
    return (*fields[:at], TIME_FIELD, *fields[at:])


STORED_SAMPLE_FIELDS: Final[tuple[RecordField, ...]] = _stored(SAMPLE_FIELDS)
"""A sample as stored and read back (run database, CSV export, RunData, sweep traces, runs viewer): the
stream's fields with :data:`TIME_FIELD` after the tick."""

GAP_FIELDS: Final[tuple[RecordField, ...]] = (
    RecordField("board", INT, "address", "I2C address of the board."),
    RecordField("first_tick", INT, "ticks", "First tick without a sample."),
    RecordField("last_tick", INT, "ticks", "Last tick without a sample (inclusive)."),
    RecordField(
        "link_lost", INT, "samples", "Samples that never arrived (lost on the link or by the device)."
    ),
    RecordField("dropped", INT, "samples", "Samples that arrived but a full consumer queue dropped."),
)
"""Ticks of one board that hold no sample, and why. Gaps are recorded, never interpolated."""

EVENT_FIELDS: Final[tuple[RecordField, ...]] = (
    RecordField("event", TEXT, "", "What happened (one of EVENT_KINDS)."),
    RecordField("time", FLOAT, "s", "Host Unix time of the event."),
    RecordField("campaign", TEXT, "", "Campaign name.", nullable=True),
    RecordField("experiment", TEXT, "", "Experiment name.", nullable=True),
    RecordField("run", TEXT, "", "The run's key in its campaign (column/experiment/repeat).", nullable=True),
    RecordField("boards", JSON, "", "Board addresses concerned."),
    RecordField("error", TEXT, "", "What failed (failure events only).", nullable=True),
    RecordField("detail", JSON, "", "Further facts (status, sample counts, the campaign file, ...)."),
)
"""A campaign or run event: started, finished, failed."""

EVENT_KINDS: Final[tuple[str, ...]] = (
    "campaign_started",
    "campaign_finished",
    "campaign_failed",
    "experiment_started",
    "experiment_finished",
    "experiment_failed",
)
"""The values of a RunEvent's ``event``."""


def _names(fields: Sequence[RecordField]) -> tuple[str, ...]:
    return tuple(f.name for f in fields)


class TelemetrySample(
    collections.namedtuple("TelemetrySample", (*_names(SAMPLE_FIELDS), "gap"), defaults=(None,))
):
    """One board's state at one device tick (fields: :data:`SAMPLE_FIELDS`). ``gap`` is set on the first
    sample after missing ones: the :class:`Gap` before it."""

    __slots__ = ()

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly form (the gap as a dict or None)."""
        record: dict[str, object] = self._asdict()
        gap = self.gap
        record["gap"] = None if gap is None else {**gap._asdict(), "lost_samples": gap.lost_samples}
        return record


class Gap(collections.namedtuple("Gap", _names(GAP_FIELDS))):
    """Ticks ``first_tick..last_tick`` (inclusive) of ``board`` have no sample (:data:`GAP_FIELDS`)."""

    __slots__ = ()

    @property
    def lost_samples(self) -> int:
        """Samples missing in the gap, whatever the cause."""
        return self.link_lost + self.dropped


class RunEvent(collections.namedtuple("RunEvent", _names(EVENT_FIELDS))):
    """A campaign or run event (fields: :data:`EVENT_FIELDS`); build it with :func:`run_event`."""

    __slots__ = ()


Record = TelemetrySample | Gap | RunEvent
"""Anything the record stream carries."""

_SAMPLE_SOURCES: Final = tuple(f.source for f in SAMPLE_FIELDS)
if any(source is None for source in _SAMPLE_SOURCES):
    raise ImportError("every sample field needs its wire source")
if any(f.live not in LIVE_REDUCTIONS for f in SAMPLE_FIELDS):
    raise ImportError(f"a sample field's live reduction must be one of {LIVE_REDUCTIONS}")

DESCRIPTOR_SCHEMA: Final = "pneumo-records/1"
"""Names the layout of :func:`descriptor` (bumped on an incompatible change)."""


def descriptor() -> dict[str, Any]:
    """The stream's descriptor, as bluesky's streams begin: every record's fields with their types and
    units. The store keeps it in each run database, MQTT publishes it in each board's retained ``meta`` and
    the dashboard sends it in its ``welcome``, so a reader builds its columns from it.

    ``sample`` are the stream's sample fields; ``stored_sample`` a stored one's (``time`` after the tick)."""
    return {
        "schema": DESCRIPTOR_SCHEMA,
        "sample": [f.describe() for f in SAMPLE_FIELDS],
        "stored_sample": [f.describe() for f in STORED_SAMPLE_FIELDS],
        "gap": [f.describe(live=False) for f in GAP_FIELDS],
        "event": [f.describe(live=False) for f in EVENT_FIELDS],
    }


def sample_from_wire(board_sample: BoardSample, tick: int, seq: int) -> TelemetrySample:
    """The sample the host records for one wire board-sample of the frame at ``tick``, sequence ``seq``."""
    values = [source(board_sample, tick, seq) for source in _SAMPLE_SOURCES]  # type: ignore[misc]
    values.append(None)
    return tuple.__new__(TelemetrySample, values)


def run_event(event: str, *, time_s: float | None = None, **fields: Any) -> RunEvent:
    """A checked event: ``event`` must be one of :data:`EVENT_KINDS` and a failure must name its ``error``;
    ``fields`` are the other :data:`EVENT_FIELDS` by name (missing ones are None, ``boards`` empty,
    ``detail`` an empty object). ``time_s`` defaults to now."""
    if event not in EVENT_KINDS:
        raise ValueError(f"event {event!r} is not one of {', '.join(EVENT_KINDS)}")
    if event.endswith("_failed") and not fields.get("error"):
        raise ValueError(f"event {event!r} needs the error that caused it")
    unknown = set(fields) - set(RunEvent._fields)
    if unknown:
        raise TypeError(
            f"run_event got unknown fields {sorted(unknown)}; EVENT_FIELDS are {RunEvent._fields}"
        )
    values = {name: fields.get(name) for name in RunEvent._fields}
    values["event"] = event
    values["time"] = time.time() if time_s is None else float(time_s)
    values["run"] = None if values["run"] is None else str(values["run"])
    values["boards"] = tuple(int(b) for b in values["boards"] or ())
    values["detail"] = dict(values["detail"] or {})
    return RunEvent(**values)
