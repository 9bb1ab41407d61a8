"""The identification command's settings: the excitation, pilot, fitting and model choices of
``pneumo-bench identify`` (the workflow: :mod:`bench.workflows.identification`).

Kept apart from the workflow, which imports the numerics (scipy, matplotlib), so that the command line
builds its options and refuses a bad one in a fraction of a second."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.errors import UsageError
from bench.experiments import registers as reg
from bench.identify.options import Criterion
from bench.identify.structures import parse_structures
from bench.workflows.session import SessionOptions, plant_settings
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS

IDENT_TIME_TOLERANCE: float = 0.5
"""A CSV time column step longer than (1 + this) Ts is a gap; shorter than (1 - this) Ts is an error."""

IDENT_ESTIMATION_FRACTION: float = 0.5
"""First part of a record used for estimation; the rest is reserved for validation (Section 2)."""

IDENT_DEFAULT_STRUCTURES: str = "2-2-1..3-3-1"
"""ARX grid tried by default (the paper: 2-2-1 up to 3-3-1)."""

IDENT_DEFAULT_CSV_DETREND: str = "chosen by the validation fit"
"""Operating-point removal for a CSV record when none is given: each treatment is tried and the
one whose model follows the validation data best is kept (:func:`csv_detrends`; a CSV's record may be a PRBS
around an operating point, a record from rest or a position record with its extend/retract asymmetry: its
statistics cannot tell which, the validation data can)."""

IDENT_DETREND_MARGIN_PCT: float = 1.0
"""A CSV's operating-point removal departs from the output's usual one only for a validation fit better by
more than this (percentage points): two treatments that fit alike give the usual model."""


IDENT_CSV_DETREND_ORDER: tuple[str, ...] = ("bias", "mean", "initial", "none")
"""After the usual one, the order a CSV's treatments are preferred in: the most general first (an input
bias estimated with the model absorbs an offset of either signal)."""


def csv_detrends(output: str) -> tuple[str, ...]:
    """The treatments a CSV record's is chosen from, the usual one for its output first (a position record:
    an input bias; a force record or another output: the means), then the others."""
    usual = IDENT_POSITION_DETREND if output == MODELS["position"]["output"] else IDENT_FORCE_DETREND
    return (usual, *(d for d in IDENT_CSV_DETREND_ORDER if d != usual))


IDENT_MIN_FIT_PCT: float = 0.0
"""A model whose validation fit (eq 5) is below this follows the data worse than the output's mean: refused,
with what to try."""

IDENT_POOR_FIT_PCT: float = 50.0
"""Below this validation fit the result is kept but said to be poor, with what to try."""

IDENT_POSITION_DETREND: str = "bias"
"""Position record: an input bias is estimated with each model (its rest position and the extend/retract
asymmetry are not known beforehand)."""

IDENT_FORCE_DETREND: str = "mean"
"""Force record: PRBS around an operating point; the means of PWM and force are removed."""

IDENT_SQUARE_BURSTS: Mapping[str, Any] = {
    "start_mm": 100.0,
    "amplitude_pwm": 255,
    "half_period_s": (0.25, 0.45),
    "retract_ratio": 1.44,
    "periods_per_burst": 5,
    "bursts": 6,
    "settle_s": 2.0,
    "warmup_periods": 1,
    "pressurise_periods": 2,
    "pressurise_half_s": 0.08,
}
"""Position: the paper's square wave of +-255 ("the signal amplitude is set to 255 and -255", Section 2)
with the rod free, in bursts from mid stroke, each after a position hold of settle_s at start_mm. Each
period extends for T_e drawn uniformly from half_period_s (once per burst on the board's generator, every
period on the host-scheduled fallback) and retracts retract_ratio x T_e. The rod extends faster than it
retracts (156 against 138 mm/s at full duty on the default plant) and reverses into a retraction more
slowly (a lag of 182 ms against 65 ms: the cap chamber must bleed first), so the zero-drift ratio is well
above the rate ratio 1.13. retract_ratio is measured by the pilot before the estimation run (IDENT_PILOT,
``bench/identify/pilot_rates.py``; a given retract ratio replaces it); the 1.44 here, what the pilot
measures on the default plant, only sizes the bursts for ``duration_s``.

Pressurising pulses open every burst (pressurise_periods periods of pressurise_half_s out and as long back,
host-written in open-loop mode, left out of the fit). The 3/2 valves vent both chambers while the rod is
held, and out of vented chambers a full-duty stroke lunges until the rod has compressed the exhausting
chamber enough for its meter-out exhaust to hold it: on the default plant the first +255 stroke from
100 mm moves 20 / 62 / 95 mm in 0.1 / 0.2 / 0.3 s, at up to 440 mm/s, so a 0.35 s extension reaches the
end stop (from 40 mm a 0.45 s one still does), and the first burst's extension tripped SOFT_LIMIT. Two
periods of 80 ms pulses end before the rod gets going (the first moves it 13 mm) and leave the rod-side
chamber at 7.0 bar and the cap side at 5.5 bar (supply 7 bar): the burst's first extension then covers
what the later ones do to within 1 % at T_e = 0.25 and 0.45 s (a 20 mm bore: 3 %), where one period of
50 ms pulses left it 3-25 % short (a 20 mm bore: 9-37 % long). The pulses leave the rod some 30 mm below
where they start (100 -> 115 -> 68 mm from the initial rest).

The warm-up burst (warmup_periods periods before the record window) leaves the rod where the holds bring
it back to after a burst (the position loop stops short of start_mm: about 72 mm on the default plant), so
every recorded burst starts from the same rest; with the first recorded burst from 100 mm instead the
fit on the preset plant fell from 94.6 to 88.3 %. On the default plant the rod then stays within
46..124 mm (soft limits 2..198 mm); one ratio for every T_e leaves a drift of up to 3.8 mm a period at
the ends of half_period_s, which the hold after the burst undoes. A burst that trips a fault or leaves
the soft limits fails the command (:func:`run_checked`)."""

IDENT_PILOT: Mapping[str, Any] = {
    "start_mm": IDENT_SQUARE_BURSTS["start_mm"],
    "amplitude_pwm": 255,
    "extend_s": 0.35,
    "retract_ratio": 1.25,
    "periods": 3,
    "settle_s": 2.0,
    "warmup_periods": 1,
    "pressurise_periods": 2,
    "pressurise_half_s": 0.08,
}
"""Position pilot (before the estimation run, unless a retract ratio is given): one burst of ``periods``
periods of +-amplitude_pwm that extend for extend_s (the bursts' mean T_e) and retract for retract_ratio x
extend_s, on the same generator as the excitation, with the bursts' warm-up burst, hold and pressurising
pulses before it; the rod brought back in position mode after. Its full-speed rates and reversal lags
give the zero-drift ratio at the bursts' mean T_e (``bench/identify/pilot_rates.py``).

It retracts about as long as the bursts do: on the default plant the rod reaches its retract speed only
some 0.3 s after a reversal, so the slope over a short retraction's last half is too low. The symmetric
pilot of 0.3 s halves this replaces measured 104 mm/s and a ratio of 1.74, with which the bursts walked
into SOFT_MIN (and out of vented chambers, without the pulses, its first extension lunged from 100 to
194.95 mm, 3 mm short of SOFT_MAX); from 100 mm, run at 1.0 / 1.227 / 1.49 it measured 109 / 126 /
136 mm/s and ratios 1.72 / 1.56 / 1.48. So a pilot whose measured ratio is far from the one it ran at
runs again at the measured one (IDENT_PILOT_RERUN_FRACTION). Its first run's 1.25 lies among the ratios
of the plants at hand (the linear plant 0.96, the preset and a 20 mm bore 1.20-1.23, an 8 mm rod 1.40,
the default plant 1.44), which keeps that run's drift to 12-13 mm a period (the linear plant down, the
default one up).

The warm-up burst and hold start it from the rest the bursts start from (after the pulses about 60 mm on
the default plant, 80 mm on the preset): the ratio depends on the chamber volumes (the preset's was 1.226
from 100 mm, is 1.196 from there). The pilot's runs then stay within 55..131 mm on the default plant,
39..128 mm on the linear plant, 75..154 mm with an 8 mm rod. Three periods: the first extension has no half
period before it for its lag, and two lags of each sign are needed (IDENT_PILOT_MIN_HALVES)."""

IDENT_PILOT_RERUN_FRACTION: float = 0.1
"""Pilot: a ratio measured this far (relative) from the one the pilot ran at runs the pilot again at the
measured one (up to IDENT_PILOT_RUNS runs), since the retract rate it measures depends on how long it
retracts (IDENT_PILOT). On the default plant: run at 1.25 it measured 1.50, run again at that 1.44 (4 %
off: done); the linear plant runs twice as well (0.98 at 1.25, then 0.96); the preset (1.196) and a
20 mm bore (1.225) once."""

IDENT_PILOT_RUNS: int = 2
"""Pilot: most runs of the pilot (each a run in ``ident.db``); the last one's ratio is used."""

IDENT_PILOT_STEADY_FRACTION: float = 0.5
"""Pilot: each half period's rate is the slope over its last half (the first part is the reversal)."""

IDENT_PILOT_MIN_HALVES: int = 2
"""Pilot: half periods of each sign needed (their medians are the rates and lags)."""

IDENT_PILOT_MIN_SAMPLES: int = 5
"""Pilot: samples a half period's steady part needs for its slope."""

IDENT_PILOT_MIN_RATE_MM_S: float = 5.0
"""Pilot: a full-duty rate below this (or of the wrong sign) is no motion, an error."""

IDENT_PILOT_RATIO_RANGE: tuple[float, float] = (0.5, 2.0)
"""Pilot: the measured retract ratio is clamped to this range (a cylinder's area ratio with its lags stays
well inside it; the default plant's is 1.44); a clamped ratio is said in the output and model.json."""

IDENT_PILOT_STOP_MARGIN_MM: float = 20.0
"""Pilot: a rod that came within this of the board's soft limits (SOFT_MIN, SOFT_MAX, read from the board)
is refused, as is a pilot that tripped a fault. The bursts' extensions are up to 0.1 s longer than the
pilot's (0.45 against 0.35 s), their retractions as much times the ratio: 16 and 20 mm further at the
default plant's 156 / 138 mm/s, so a pilot that close is that close to a fault in a burst. A 5 mm margin
to the 0..200 mm stroke let a lunging pilot's 194.95 mm through, 3 mm short of SOFT_MAX."""

IDENT_POSITION_EXCITATIONS: tuple[str, ...] = ("board", "host")
"""Who times the position square wave (the first is the default): the board's generator with
SQUARE_HIGH_TICKS, one period per burst (``board_square_plan``), or the host writing PWM_OPEN_LOOP at each
switching tick, a new period every period (``balanced_square_plan``, the fallback for firmware without
SQUARE_HIGH_TICKS)."""

IDENT_VALIDATION_SEED_OFFSET: int = 1000
"""The position validation run draws its half periods from seeds this far from the estimation run's (a
separate excitation, recorded in the same command)."""

IDENT_SQUARE_SEED: int = 1
"""Seed of the estimation run's half periods (burst i uses seed + i)."""

IDENT_PRBS_PARAMS: Mapping[str, Any] = {
    "clamp_mm": 30.0,
    "seed": 0x1AC,
    "bits": 10,
    "hold_ticks": 5,
    "amplitude_pwm": 20,
    "offset_pwm": 65,
    "duration_s": 20.0,
}
"""Force estimation run: PRBS 65 +- 20 PWM with the rod clamped (``ident_prbs``) at 30 mm, the paper
campaign's "fixed position": near the retracted end the small chamber gives eq 7's slow pole; at 100 mm
the pole is 0.986 against eq 7's 0.958 (docs/plant.md, "Identification"; ``--clamp-mm`` for another).
Both levels stay above the valves' dead zone (41 counts, docs/plant.md) with a margin of 4 counts: at 60
+- 20 the low level 40 never opened the valve, a clipping no linear model follows (validation fit 89 %
instead of 93 %). 20 s: the 0.84 N force quantisation needs the data (10 s fit the linear plant's eq 7 to
only 84 %)."""

IDENT_PRBS_VALIDATION: Mapping[str, Any] = {"seed": 0x0B5, "bits": 9}
"""Force validation run: the same PRBS levels and bit hold from another register length and seed, a
different m-sequence (not a cyclic shift of the estimation run's), recorded in the same command after the
estimation run."""

MODELS: Mapping[str, Mapping[str, str]] = {
    "position": {"output": "position_mm", "detrend": IDENT_POSITION_DETREND, "kind": "ident_board_square"},
    "force": {"output": "force_n", "detrend": IDENT_FORCE_DETREND, "kind": "ident_prbs"},
}
"""The models a board identifies: the output fitted, the default operating-point removal, the run kind."""


def mean_burst_s() -> float:
    """Mean length of one position burst, s: periods x (1 + retract ratio) x mean half period."""
    lo, hi = IDENT_SQUARE_BURSTS["half_period_s"]
    ratio = float(IDENT_SQUARE_BURSTS["retract_ratio"])
    return int(IDENT_SQUARE_BURSTS["periods_per_burst"]) * (1.0 + ratio) * (lo + hi) / 2.0


@dataclass(frozen=True)
class IdentifyOptions:
    """Everything ``pneumo-bench identify`` is told.

    The source: a board (``model`` position or force, through ``session``; ``board`` its address) or a CSV
    file (``from_csv`` with ``input_column``, ``output_column``, ``ts_s`` and optionally ``time_column``;
    ``model`` then only puts the paper's model beside the result). The fit: the ARX grid ``structures``,
    the criterion ``select``, the operating-point removal ``detrend`` (None: the model's default on a
    board, chosen by the validation fit for a CSV), ``estimation_fraction`` (CSV only), ``split_at_gaps``.
    On a board: ``duration_s`` of each run, ``excitation`` (position: ``board`` or ``host``),
    ``retract_ratio`` (skips the pilot), ``clamp_mm`` (force: where the rod is clamped; None: the
    default of IDENT_PRBS_PARAMS), ``registers`` (engineering values by name, written before each run
    after the plant's own settings, e.g. ``{"FORCE_LIMIT": 0}`` for a cylinder stronger than its limit).
    ``out``:
    the output folder (None: a new ``identify-<model>-<time>`` folder, or ``<csv>-identify`` beside the
    CSV).
    """

    model: str | None = None
    from_csv: Path | None = None
    input_column: str | None = None
    output_column: str | None = None
    ts_s: float | None = None
    time_column: str | None = None
    structures: str = IDENT_DEFAULT_STRUCTURES
    select: Criterion = Criterion.FPE
    estimation_fraction: float = IDENT_ESTIMATION_FRACTION
    detrend: str | None = None
    split_at_gaps: bool = False
    duration_s: float | None = None
    excitation: str = IDENT_POSITION_EXCITATIONS[0]
    retract_ratio: float | None = None
    clamp_mm: float | None = None
    registers: Mapping[str, float] = field(default_factory=dict)
    out: Path | None = None
    board: int = DEFAULT_ACTUATOR_ADDRESS
    session: SessionOptions = field(default_factory=SessionOptions)
    where: tuple[str, ...] = ()
    """CSV row filters (``mode=5``, ``board!=17``); none: the default of :func:`csv_rows`."""
    all_rows: bool = False
    """CSV: fit every row, even of the bench's own export (no default filter)."""

    def run_registers(self) -> dict[str, float]:
        """What each run writes before it starts: the plant's settings, then the options' registers."""
        return {**plant_settings(self.session), **self.registers}

    @property
    def on_board_generator(self) -> bool:
        """True when the board's own generator times the position square wave."""
        return self.excitation == IDENT_POSITION_EXCITATIONS[0]


def check_options(options: IdentifyOptions) -> None:
    """Refuse, before anything runs, options that cannot work together (UsageError)."""
    parse_structures(options.structures)  # a bad grid fails before anything runs
    if options.from_csv is not None:
        missing = [
            flag
            for flag, value in (
                ("--input", options.input_column),
                ("--output", options.output_column),
                ("--ts", options.ts_s),
            )
            if value is None
        ]
        if missing:
            raise UsageError(f"--from-csv needs {', '.join(missing)}")
        if options.session.port is not None:
            raise UsageError("--from-csv and --port exclude each other: fit a file or run a board")
        from bench.workflows.loaders import check_csv_file  # numpy only: the fit's imports take seconds

        check_csv_file(Path(options.from_csv))
    elif options.model is None:
        raise UsageError("say which model to identify on the board: --model position|force (or --from-csv)")
    if options.clamp_mm is not None and (options.from_csv is not None or options.model != "force"):
        raise UsageError("--clamp-mm places the clamp of a force identification on a board (--model force)")
    if options.clamp_mm is not None:
        lo, hi = reg.engineering_range(reg.POSITION_SETPOINT)
        if not lo <= options.clamp_mm <= hi:
            raise UsageError(f"--clamp-mm {options.clamp_mm:g} is outside the stroke, {lo:g}..{hi:g} mm")
