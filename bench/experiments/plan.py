"""An experiment as a plan over device time: steps at device ticks, relative to the plan's start.

A plan is data (built by :mod:`bench.experiments.builders`, run by :mod:`bench.experiments.executor`):

- :class:`Write` register values (engineering units) to the board, landing exactly at a tick through the
  protocol's tick-scheduled SyncWrite (mode changes are writes of ``MODE``);
- :class:`Fixture` steps (attach or remove a payload, clamp or free the rod): the emulator's fixture device
  applies them at the tick; on real hardware the operator is asked and the plan waits;
- one :class:`Record` window: the telemetry samples with ``start <= tick < start + duration`` (relative to
  the plan's start) go to the run's database, on a time axis that is 0 at the window's start.

Ticks are device ticks of Ts = 0.01 s; a plan ends at :attr:`Plan.end_tick`.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from protocol.constants import TICK_PERIOD_S


@dataclass(frozen=True, slots=True)
class Write:
    """Write these registers (name -> engineering value) atomically at ``tick``."""

    tick: int
    values: Mapping[str, float]
    label: str = ""
    """What this write means for people and plots (e.g. ``"step"``, ``"mode compliance"``)."""


@dataclass(frozen=True, slots=True)
class Fixture:
    """A lab step at ``tick``: set the payload (kg) and/or clamp (True) or free (False) the rod."""

    tick: int
    payload_kg: float | None = None
    clamped: bool | None = None
    label: str = ""

    def describe(self) -> str:
        """What the operator is asked to do on real hardware."""
        parts: list[str] = []
        if self.payload_kg is not None:
            parts.append(
                f"attach a {self.payload_kg:g} kg mass to the rod (the rod must hang vertically, rod down, "
                "so that the mass pulls along it)"
                if self.payload_kg > 0
                else "remove the mass from the rod"
            )
        if self.clamped is not None:
            parts.append("clamp the rod where it is" if self.clamped else "release the rod clamp")
        return " and ".join(parts) if parts else "nothing"


@dataclass(frozen=True, slots=True)
class Record:
    """Record telemetry for ``duration`` ticks from ``tick``."""

    tick: int
    duration: int

    @property
    def end(self) -> int:
        """First tick after the window."""
        return self.tick + self.duration


Step = Write | Fixture
"""What happens at a tick (the record window is held apart)."""


@dataclass(frozen=True, slots=True)
class Plan:
    """Steps at ticks relative to the start, one record window, and what the analysis needs to know."""

    kind: str
    steps: tuple[Step, ...]
    record: Record
    params: Mapping[str, object] = field(default_factory=lambda: MappingProxyType({}))
    """The experiment's validated parameters (units in the names), kept with the run."""

    def __post_init__(self) -> None:
        ticks = [s.tick for s in self.steps]
        if any(t < 0 for t in ticks):
            raise ValueError(f"plan {self.kind}: a step lies before the start: ticks {ticks}")
        if ticks != sorted(ticks):
            raise ValueError(f"plan {self.kind}: steps are not in tick order: {ticks}")
        if self.record.tick < 0 or self.record.duration <= 0:
            raise ValueError(f"plan {self.kind}: bad record window {self.record}")

    @property
    def end_tick(self) -> int:
        """The tick at which the plan is over: the end of the record window or the last step."""
        last = self.steps[-1].tick + 1 if self.steps else 0
        return max(self.record.end, last)

    @property
    def device_s(self) -> float:
        """Device time the plan takes, s."""
        return self.end_tick * TICK_PERIOD_S

    @property
    def hangs_mass(self) -> bool:
        """Whether a step hangs a payload on the rod (the experiment needs gravity along it)."""
        return any(isinstance(s, Fixture) and (s.payload_kg or 0.0) > 0.0 for s in self.steps)

    def groups(self) -> Iterator[tuple[int, tuple[Step, ...]]]:
        """The steps grouped by tick, in order: (tick, steps at that tick in plan order)."""
        i = 0
        steps = self.steps
        while i < len(steps):
            tick = steps[i].tick
            j = i
            while j < len(steps) and steps[j].tick == tick:
                j += 1
            yield tick, steps[i:j]
            i = j

    def describe(self) -> list[dict[str, object]]:
        """The steps as plain dicts (for the run's metadata and the report)."""
        out: list[dict[str, object]] = []
        for s in self.steps:
            if isinstance(s, Write):
                out.append({"tick": s.tick, "write": dict(s.values), "label": s.label})
            else:
                out.append(
                    {"tick": s.tick, "payload_kg": s.payload_kg, "clamped": s.clamped, "label": s.label}
                )
        out.append({"tick": self.record.tick, "record_ticks": self.record.duration, "label": "record"})
        return out
