"""One task's runs reduced to the metrics of its row, and the pass criteria on them. Pure: run summaries and
arrays in, flat ``{name: value}`` mappings out.

A metric is named ``<run>.<metric>``, ``<run>`` as :func:`bench.sweep.spec.run_label` names a run
(``position_step``, ``compliance[ks_n_per_mm=2]``, ``force_step.r2`` when it repeats). Its metrics are the
numbers its experiment kind's report summarises (``bench.report.kinds``; the conventions of
``bench.report.metrics``: 10-90 % rise, 2 % settling, the paper's %e_ss), flattened:

- the steps of a step kind are reduced to the worst step, for each of :data:`STEP_WORST_FIELDS` (a
  criterion then holds for every step; a step that never settles makes the settling time NaN, the worst);
- nested figures are joined with dots (``position_step.settling_s`` of a compliance run), lists and
  mappings keyed by numbers get brackets (``deflection.at_delay_mm[0.5]``); a figure of the whole record
  named like a step figure is prefixed ``record_`` (``record_rms_error``: over the record, not a step);

and the control effort, from the recorded PWM: :data:`EFFORT_FIELDS`; and ``fault_bits``, the FAULTS bits
the board latched during the record (docs/protocol.md): a run whose board faulted (a soft limit, an
implausible encoder jump) passes no criterion, since its response is the safety stop's, not the loop's.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from protocol.constants import TICK_PERIOD_S, FaultBit

STEP_WORST_FIELDS: tuple[str, ...] = ("rise_s", "settling_s", "overshoot_pct", "ess_pct", "rms_error")
"""Step figures where more is worse, each the largest over a run's steps (``bench.report.metrics``)."""

EFFORT_FIELDS: tuple[str, ...] = ("effort_pwm_rms", "pwm_travel_per_s")
"""Control effort over the record window: the RMS of the PWM command (counts; the valves' mean duty and
the air they pass), and its travel, sum |u(k) - u(k-1)| per second (counts/s; how hard the on/off valves
are driven back and forth, their wear)."""

RUN_FIELDS: frozenset[str] = frozenset(
    {"column", "experiment", "kind", "variant", "repeat", "status", "samples", "lost_samples", "db", "error"}
)
"""What every run summary holds about the run rather than its response (``bench.report.analysis``)."""

FAULT_FIELD = "fault_bits"
"""The FAULTS bits latched during a run's record, as a metric (0: none)."""

IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if IDENTIFIER.match(key) else f"{prefix}[{key}]"


def _worst(values: Sequence[float]) -> float:
    """The largest value; NaN when any is NaN (a step with no settling time is the worst step)."""
    arr = np.asarray(values, dtype=float)
    return float(np.max(arr)) if arr.size and not np.any(np.isnan(arr)) else math.nan


def flatten(summary: Mapping[str, Any], prefix: str) -> dict[str, float]:
    """The numbers of one run's summary as ``{prefix.name: value}`` (see the module docstring)."""
    out: dict[str, float] = {}
    for key, value in summary.items():
        if key in RUN_FIELDS:
            continue
        name = _join(prefix, str(key))
        if key == "steps" and isinstance(value, list):
            steps = [s for s in value if isinstance(s, Mapping)]
            for field in STEP_WORST_FIELDS:
                values = [float(s[field]) if _is_number(s.get(field)) else math.nan for s in steps]
                out[_join(prefix, field)] = _worst(values)
        elif _is_number(value) or value is None:  # None: a NaN the summary already turned into null
            if "steps" in summary and key in STEP_WORST_FIELDS:
                name = _join(prefix, f"record_{key}")
            out[name] = math.nan if value is None else float(value)
        elif isinstance(value, Mapping):
            out.update(flatten(value, name))
        elif isinstance(value, list) and all(_is_number(v) for v in value):
            out.update({f"{name}[{i}]": float(v) for i, v in enumerate(value)})
    return out


def effort(time_s: ArrayLike, pwm: ArrayLike) -> dict[str, float]:
    """:data:`EFFORT_FIELDS` of a record (NaN for fewer than two samples)."""
    t = np.asarray(time_s, dtype=float)
    u = np.asarray(pwm, dtype=float)
    if u.size < 2:
        return dict.fromkeys(EFFORT_FIELDS, math.nan)
    duration_s = float(t[-1] - t[0]) + TICK_PERIOD_S
    return {
        "effort_pwm_rms": float(np.sqrt(np.mean(u**2))),
        "pwm_travel_per_s": float(np.sum(np.abs(np.diff(u)))) / duration_s,
    }


def fault_names(bits: int) -> str:
    """``SOFT_LIMIT|SENSOR`` for the FAULTS bits ``bits``."""
    return "|".join(f.name for f in FaultBit if f & bits and f.name) or "none"


def run_metrics(
    label: str, summary: Mapping[str, Any], time_s: ArrayLike, pwm: ArrayLike, fault_bits: int = 0
) -> dict[str, float]:
    """The metrics of one completed run named ``label``."""
    out = flatten(summary, label)
    out.update({_join(label, k): v for k, v in effort(time_s, pwm).items()})
    out[_join(label, FAULT_FIELD)] = float(fault_bits)
    return out


def evaluate(
    criteria: Sequence[Any], metrics: Mapping[str, float], faults: Mapping[str, int] | None = None
) -> tuple[bool, tuple[str, ...]]:
    """(every criterion holds and no run faulted, the labels of what does not hold). ``criteria`` are
    :class:`bench.sweep.spec.Criterion`; a missing metric fails its criterion; ``faults`` maps a run's
    name to the FAULTS bits it latched."""
    failed = [c.label for c in criteria if not c.holds(metrics.get(c.metric))]
    failed += [f"{run}: no fault (got {fault_names(bits)})" for run, bits in (faults or {}).items() if bits]
    return not failed, tuple(failed)
