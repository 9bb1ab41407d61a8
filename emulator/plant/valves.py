"""The valves under PWM: the command each solenoid gets, its armature's lift, and the flow weights.

**Command.** One PWM generator with a signed duty -255..255 and carrier period T (``pwm_period_s``): at
the start of every carrier period it latches the duty then in force (the compare register is buffered, as
a microcontroller's PWM is), and the command of solenoid 1 (+duty) or 2 (-duty) is high for
|duty| / 255 x T from the period's start. Periods run on from the plant's start, so a carrier that does not
divide the sample time carries its phase from sample to sample.

**Armature.** Each solenoid drives an armature of lift s in [0, 1] (0 closed, 1 open), a piecewise linear
motion of four times (Festo, SMC and Bosch datasheets give "switching times" that are their sums):

- *opening delay* t_d,on: the coil current rises to the pull-in force; the armature starts to open only if
  the command is still high when the delay has passed (a pulse of at most t_d,on never moves it);
- *opening time* t_open: the travel from closed to open, ds/dt = 1 / t_open;
- *closing delay* t_d,off: the current decays to the drop-out force; a command that rises again within it
  keeps the armature where it is going;
- *closing time* t_close: the travel back, ds/dt = -1 / t_close.

So a pulse shorter than t_d,on + t_open opens the valve only partly, to (t_pulse - t_d,on) / t_open, before
it falls back: the flow against duty comes from the armature, not from a map. Zero travel times give the
valves of a pure delay (open time per period t_pulse - t_d,on + t_d,off), the plant before armature
dynamics.

**Arrangement** (``layout``, what the valves do at rest): each path (supply and exhaust of each chamber)
opens with an armature's lift s or closes with it (1 - s):

- ``"3/2"``: two 3/2 valves, valve i connects chamber i to the supply when energised, to the exhaust at rest
  (PWM 0 vents both chambers);
- ``"closed_centre"`` (``"5/3"``): one 5/3 closed-centre valve, solenoid 1 connects chamber 1 to the supply
  and chamber 2 to the exhaust, solenoid 2 the reverse; at rest both chambers are shut (the air is held);
- ``"pressure_centre"``: a 5/3 pressure-centre valve, at rest both chambers on the supply; solenoid 1 vents
  chamber 2 (chamber 1 stays on the supply), solenoid 2 vents chamber 1;
- ``"2/2"``: four 2/2 valves that hold at rest, a fill and an exhaust valve per chamber; +PWM opens the fill
  valve of chamber 1 and the exhaust valve of chamber 2 (each with its own chamber's timing), -PWM the other
  two.

**Weights.** A path's flow is its full-open ISO 6358 flow times a weight in [0, 1]. A valve opened to lift s
passes a conductance s C_v; in series with a restriction C_r (the port restriction, and the supply line
when it has no volume) the path passes C(s) = (1 / (s C_v)^2 + 1 / C_r^2)^(-1/2), so its weight is
C(s) / C(1) (:func:`series_weight`, with r = C_v / C_r).

:func:`schedule` gives one sample's integration substeps: the sample is cut at every instant a lift starts
or stops moving, each piece into substeps of at most ``max_step_s``, every substep with the weights at its
midpoint (exact for the lifts, which are linear within a piece). Mode ``"averaged"`` instead applies each
path's mean weight over the sample as one constant piece.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

from protocol.constants import PWM_MAX

MIN_STEP_S: float = 1e-7
"""Shortest integration piece: pieces shorter than this are merged into their neighbours."""

_EPS = 1e-12


@dataclass(frozen=True, slots=True)
class ArmatureTiming:
    """The four times of one solenoid valve's armature (s): see the module docstring."""

    opening_delay_s: float
    opening_time_s: float
    closing_delay_s: float
    closing_time_s: float


class Armature(NamedTuple):
    """The state of one armature between samples (hashable: the schedule cache's key)."""

    command: bool
    """The solenoid's command at the end of the last sample."""
    drive: bool
    """Whether the armature is pulled open (the coil force) or released."""
    pending_s: float
    """Time until ``drive`` follows ``command`` (a delay running), or -1 when none runs."""
    lift: float
    """Armature lift, 0 closed .. 1 open."""


CLOSED = Armature(False, False, -1.0, 0.0)
"""An armature at rest, closed, its command low."""


class Pwm(NamedTuple):
    """The PWM generator's state between samples: the phase within the running carrier period (s) and the
    pulse it latched, signed (s; > 0 drives solenoid 1, < 0 solenoid 2)."""

    phase_s: float
    latched_s: float


PWM_START = Pwm(0.0, 0.0)

Path = tuple[int, bool] | None
"""A path's armature (index into the layout's armatures) and whether it closes as the lift grows (True)."""


@dataclass(frozen=True, slots=True)
class Layout:
    """A valve arrangement: its armatures (the solenoid sign that energises each, and whose chamber's timing
    it has: 1 or 2) and the armature of each path (supply 1, exhaust 1, supply 2, exhaust 2)."""

    armatures: tuple[tuple[int, int], ...]
    paths: tuple[Path, Path, Path, Path]


LAYOUTS: dict[str, Layout] = {
    "3/2": Layout(((1, 1), (-1, 2)), ((0, False), (0, True), (1, False), (1, True))),
    "closed_centre": Layout(((1, 1), (-1, 2)), ((0, False), (1, False), (1, False), (0, False))),
    "pressure_centre": Layout(((1, 1), (-1, 2)), ((1, True), (1, False), (0, True), (0, False))),
    "2/2": Layout(((1, 1), (1, 2), (-1, 2), (-1, 1)), ((0, False), (3, False), (2, False), (1, False))),
}
LAYOUTS["5/3"] = LAYOUTS["closed_centre"]
"""The arrangements by name (``valves.layout``); "5/3" is the closed centre's older name."""


def series_weight(x: float, r: float) -> float:
    """Weight of a path whose valve is open to ``x`` (0..1) in series with a restriction, ``r`` = C_v / C_r
    (0: no restriction): C(x) / C(1) with C(x) = (1/(x C_v)^2 + 1/C_r^2)^(-1/2)."""
    if x <= 0.0:
        return 0.0
    if r == 0.0 or x >= 1.0:
        return min(x, 1.0)
    return x * math.sqrt((1.0 + r * r) / (1.0 + x * x * r * r))


def pulse_s(duty: int, period_s: float) -> float:
    """Command pulse length of a duty magnitude 0..255 in one PWM period."""
    return min(abs(duty), PWM_MAX) / PWM_MAX * period_s


def command_intervals(
    duty: int, pwm: Pwm, period_s: float, sample_s: float
) -> tuple[list[tuple[float, float, int]], Pwm]:
    """The high intervals (start, end, solenoid sign) of the command within one sample at ``duty``, and the
    generator's state after it (module docstring: the duty latched at each period's start)."""
    pulse = pulse_s(duty, period_s) * (1 if duty > 0 else -1 if duty < 0 else 0)
    out: list[tuple[float, float, int]] = []
    phase, latched = pwm
    t = 0.0
    if phase > _EPS:  # the running period, with the pulse it latched
        start = -phase
        end = start + abs(latched)
        if latched and end > _EPS:
            out.append((0.0, min(end, sample_s), 1 if latched > 0 else -1))
        t = period_s - phase
    while t < sample_s - _EPS:
        latched = pulse
        if pulse:
            out.append((t, min(t + abs(pulse), sample_s), 1 if pulse > 0 else -1))
        t += period_s
    phase = sample_s - (t - period_s)
    if abs(phase - period_s) < 1e-9 or phase < 1e-9:
        phase = 0.0
    merged: list[tuple[float, float, int]] = []
    for a, b, sign in out:
        if merged and merged[-1][2] == sign and a - merged[-1][1] <= MIN_STEP_S:
            merged[-1] = (merged[-1][0], b, sign)
        else:
            merged.append((a, b, sign))
    return merged, Pwm(phase, latched)


def _edges(command: bool, highs: list[tuple[float, float]], sample_s: float) -> list[tuple[float, bool]]:
    """The command's edges (time, new level) within a sample, from its level just before the sample and its
    high intervals in the sample (a high interval that reaches the sample's end goes on into the next)."""
    edges: list[tuple[float, bool]] = []
    level = command
    for a, b in highs:
        if a > _EPS and level:
            edges.append((0.0, False))
            level = False
        if not level:
            edges.append((a, True))
        level = True
        if b < sample_s - _EPS:
            edges.append((b, False))
            level = False
    if level and not highs:
        edges.append((0.0, False))
    return edges


Piece = tuple[float, float, float, float]
"""A stretch (t0, t1, lift at t0, lift at t1) of an armature's motion, linear in between."""


def armature_motion(
    state: Armature, highs: list[tuple[float, float]], timing: ArmatureTiming, sample_s: float
) -> tuple[list[Piece], Armature]:
    """The lift over one sample as pieces covering 0..``sample_s`` (a zero travel time is a jump between
    two pieces), and the state after it, for a solenoid whose command is high on ``highs`` (module doc)."""
    edges = _edges(state.command, highs, sample_s)
    command, drive, lift = state.command, state.drive, state.lift
    fire = state.pending_s if state.pending_s >= 0.0 else math.inf
    t = 0.0
    pieces: list[Piece] = []
    i = 0
    while True:
        if drive and lift < 1.0 and timing.opening_time_s <= 0.0:
            lift = 1.0
        elif not drive and lift > 0.0 and timing.closing_time_s <= 0.0:
            lift = 0.0
        rate = 0.0
        stop = math.inf
        if drive and lift < 1.0:
            rate = 1.0 / timing.opening_time_s
            stop = t + (1.0 - lift) * timing.opening_time_s
        elif not drive and lift > 0.0:
            rate = -1.0 / timing.closing_time_s
            stop = t + lift * timing.closing_time_s
        t_edge = edges[i][0] if i < len(edges) else math.inf
        t_next = min(t_edge, fire, stop, sample_s)
        if t_next == stop:
            end_lift = 1.0 if rate > 0.0 else 0.0
        else:
            end_lift = min(1.0, max(0.0, lift + rate * (t_next - t)))
        if t_next > t:
            _add_piece(pieces, (t, t_next, lift, end_lift))
        t, lift = t_next, end_lift
        if t >= sample_s and t_edge >= sample_s and fire >= sample_s:
            break
        if t == fire:
            drive, fire = command, math.inf
        if t == t_edge:
            command = edges[i][1]
            i += 1
            if command == drive:
                fire = math.inf
            else:
                delay = timing.opening_delay_s if command else timing.closing_delay_s
                fire = t + delay if delay > 0.0 else math.inf
                if delay <= 0.0:
                    drive = command
    pending = fire - sample_s if math.isfinite(fire) else -1.0
    return pieces, Armature(command, drive, pending, lift)


def _add_piece(pieces: list[Piece], piece: Piece) -> None:
    """Append, joining a constant piece to a constant predecessor at the same lift."""
    if pieces:
        t0, _, s0, s1 = pieces[-1]
        if s0 == s1 == piece[2] == piece[3]:
            pieces[-1] = (t0, piece[1], s0, s1)
            return
    pieces.append(piece)


def lift_at(pieces: list[Piece], t: float) -> float:
    """The lift at ``t`` (within a piece; at a boundary, the later piece's start)."""
    for t0, t1, s0, s1 in pieces:
        if t0 <= t < t1:
            return s0 if s0 == s1 else s0 + (s1 - s0) * (t - t0) / (t1 - t0)
    return pieces[-1][3]


def _moves(pieces: list[Piece], a: float, b: float) -> bool:
    """Whether the lift changes within (a, b) (which lies within one piece)."""
    mid = 0.5 * (a + b)
    for t0, t1, s0, s1 in pieces:
        if t0 <= mid < t1:
            return s0 != s1
    return False


Substep = tuple[int, float, float, float, float, float]
"""(count, length in s, weights supply 1, exhaust 1, supply 2, exhaust 2): ``count`` substeps alike."""


@dataclass(frozen=True, slots=True)
class ValveSetup:
    """What :func:`schedule` needs to know of the valves (built once per plant)."""

    layout: Layout
    timings: tuple[ArmatureTiming, ArmatureTiming]
    """Chamber 1's and chamber 2's valve timing."""
    ratios: tuple[float, float, float, float]
    """Each path's C_v / C_r (:func:`series_weight`; 0 for none)."""
    period_s: float
    sample_s: float
    max_step_s: float
    averaged: bool = False


def _weights(setup: ValveSetup, lifts: list[float]) -> tuple[float, float, float, float]:
    out = []
    for path, r in zip(setup.layout.paths, setup.ratios, strict=True):
        if path is None:
            out.append(0.0)
            continue
        index, closes = path
        x = 1.0 - lifts[index] if closes else lifts[index]
        out.append(series_weight(x, r))
    return out[0], out[1], out[2], out[3]


def sample_motion(
    duty: int, pwm: Pwm, armatures: tuple[Armature, ...], setup: ValveSetup
) -> tuple[list[list[Piece]], Pwm, tuple[Armature, ...]]:
    """Every armature's motion over one sample at ``duty`` and the generator's and armatures' states after
    it."""
    highs, pwm_after = command_intervals(duty, pwm, setup.period_s, setup.sample_s)
    motions = []
    after = []
    for (sign, chamber), state in zip(setup.layout.armatures, armatures, strict=True):
        mine = [(a, b) for a, b, s in highs if s == sign]
        pieces, new = armature_motion(state, mine, setup.timings[chamber - 1], setup.sample_s)
        motions.append(pieces)
        after.append(new)
    return motions, pwm_after, tuple(after)


def weights_at(setup: ValveSetup, motions: list[list[Piece]], t: float) -> tuple[float, float, float, float]:
    """The four path weights at time ``t`` into the sample of ``motions``."""
    return _weights(setup, [lift_at(p, t) for p in motions])


def schedule(
    duty: int, pwm: Pwm, armatures: tuple[Armature, ...], setup: ValveSetup
) -> tuple[list[Substep], Pwm, tuple[Armature, ...]]:
    """One sample at ``duty``: its substeps (module docstring) and the generator's and armatures' states
    after it."""
    motions, pwm_after, after = sample_motion(duty, pwm, armatures, setup)
    steps = _averaged(setup, motions) if setup.averaged else _switched(setup, motions)
    return steps, pwm_after, after


def _switched(setup: ValveSetup, motions: list[list[Piece]]) -> list[Substep]:
    sample = setup.sample_s
    cuts = sorted(
        {0.0, sample, *(t for pieces in motions for p in pieces for t in p[:2] if 0.0 < t < sample)}
    )
    steps: list[Substep] = []
    pending = 0.0
    for a, b in itertools.pairwise(cuts):
        if b - a <= MIN_STEP_S:
            pending += b - a
            continue
        a -= pending
        pending = 0.0
        moving = any(_moves(p, a, b) for p in motions)
        n = max(1, math.ceil((b - a) / setup.max_step_s - 1e-9))
        h = (b - a) / n
        if not moving:
            w = _weights(setup, [lift_at(p, 0.5 * (a + b)) for p in motions])
            _append(steps, (n, h, *w))
            continue
        for k in range(n):
            mid = a + (k + 0.5) * h
            _append(steps, (1, h, *_weights(setup, [lift_at(p, mid) for p in motions])))
    if pending and steps:
        count, h, *w = steps[-1]
        steps[-1] = (count, h + pending / count, *w)  # type: ignore[assignment]
    return steps


def _append(steps: list[Substep], step: Substep) -> None:
    if steps and steps[-1][2:] == step[2:] and abs(steps[-1][1] - step[1]) < 1e-15:
        steps[-1] = (steps[-1][0] + step[0], *steps[-1][1:])  # type: ignore[assignment]
    else:
        steps.append(step)


def _averaged(setup: ValveSetup, motions: list[list[Piece]]) -> list[Substep]:
    """The mean of each path's weight over the sample (midpoint rule on a fine grid), one constant piece."""
    sample = setup.sample_s
    n_grid = 200
    sums = [0.0, 0.0, 0.0, 0.0]
    for k in range(n_grid):
        t = (k + 0.5) * sample / n_grid
        w = _weights(setup, [lift_at(p, t) for p in motions])
        for i in range(4):
            sums[i] += w[i] / n_grid
    n = max(1, math.ceil(sample / setup.max_step_s - 1e-9))
    return [(n, sample / n, sums[0], sums[1], sums[2], sums[3])]


def initial_armatures(layout: Layout) -> tuple[Armature, ...]:
    """Every armature at rest, closed."""
    return tuple(CLOSED for _ in layout.armatures)
