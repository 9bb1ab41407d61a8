"""``pneumo-bench fit-plant paper|runs|resume``: fit the physical plant's parameters to measured behaviour
(docs/plant.md, "The fit").

    pneumo-bench fit-plant paper --out fits/paper --budget 2000          # the paper's figures
    pneumo-bench fit-plant runs my_rig.db other.csv --out fits/rig       # a user's recorded runs
    pneumo-bench fit-plant runs my_rig.db --vary valves.c_supply_1_dm3_s_bar,friction.static_n
    pneumo-bench fit-plant resume fits/paper                              # continue a stopped fit
    pneumo-bench fit-plant finish fits/paper                              # end it with the best so far
    pneumo-bench fit-plant report fits/paper                              # its report written again
    pneumo-bench fit-plant ranges                                         # the parameters and ranges

Each evaluation replays the target's command sequences in process (the emulator's firmware and plant, no
emulator process, no link); the evaluations run on a local process pool (``--workers``) or a Dask cluster
(``--scheduler``). The output folder ends with ``plant.toml`` (give it to any command as ``--plant-params``)
and ``fit_report.md``. Exit codes: 0 the fit ran (its figures, green or red, are in the report), 1 the
cluster failed, 2 a bad option, recording or parameter file (nothing is written), 130 interrupted (resume
continues where it stopped).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from bench.cli.common import EXIT_OK, EXIT_USAGE, guarded, print_json
from bench.errors import UsageError
from bench.launcher import use_plant_impl

NAME = "fit-plant"
HELP = "fit the physical plant's parameters to the paper's figures or to recorded runs"


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def _range(text: str) -> tuple[str, tuple[float, float]]:
    name, _, span = text.partition("=")
    low, _, high = span.partition(":")
    try:
        return name.strip(), (float(low), float(high))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--range takes NAME=LOW:HIGH, got {text!r}") from None


def _search_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, metavar="DIR", required=True, help="the fit's folder (new)")
    parser.add_argument(
        "--budget", type=_positive_int, metavar="N", help="most evaluations (default: maxiter decides)"
    )
    parser.add_argument(
        "--popsize",
        type=_positive_int,
        default=2,
        metavar="P",
        help="population = P x parameters (default 2)",
    )
    parser.add_argument(
        "--maxiter", type=_positive_int, default=30, metavar="G", help="most generations (default 30)"
    )
    parser.add_argument("--seed", type=int, default=1, help="the search's seed (default 1)")
    parser.add_argument(
        "--vary",
        type=_names,
        metavar="NAMES",
        help="comma-separated parameters to move (default: every documented range)",
    )
    parser.add_argument(
        "--layouts",
        type=_names,
        metavar="NAMES",
        help="valve arrangements the fit may choose (default: all; one: fixed)",
    )
    parser.add_argument(
        "--range",
        type=_range,
        action="append",
        metavar="NAME=LOW:HIGH",
        help="search NAME within LOW..HIGH only (inside its physical range; repeatable)",
    )
    parser.add_argument(
        "--base",
        metavar="FILE|PRESET",
        help="plant parameter file or shipped preset the search starts from and the unmoved parameters "
        "come from (default: the default plant)",
    )
    parser.add_argument(
        "--no-sensitivity", action="store_true", help="skip the sensitivity ranking at the end"
    )
    _executor_options(parser)


def _executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers", type=_positive_int, metavar="N", help="local worker processes (default: every core)"
    )
    parser.add_argument(
        "--scheduler", metavar="URL", help="run the evaluations on the Dask cluster at URL instead"
    )
    parser.add_argument(
        "--plant-impl",
        dest="plant_impl",
        default="python",
        metavar="{python,c}",
        help="what integrates the candidates' physical plant in the local pool: python (default, the "
        "reference) or c (the same samples bit for bit, about 2.7x faster evaluations); a Dask cluster's "
        "workers read their own $PNEUMO_EMULATOR_PLANT_IMPL",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary as the last line")


def _use_plant_impl(args: argparse.Namespace) -> None:
    """The evaluations' plant implementation, set (and the C plant built) before the pool starts, whose
    workers inherit it through the emulator's environment variable (emulator/replay.py)."""
    use_plant_impl(args.plant_impl)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(NAME, help=HELP, description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="fit_command", metavar="TARGET")
    p_paper = sub.add_parser("paper", help="fit to the paper's measured figures (built in)")
    p_paper.add_argument(
        "--campaign", type=Path, metavar="FILE", help="a campaign file instead of the built-in paper"
    )
    _search_options(p_paper)
    p_paper.set_defaults(func=_paper)
    p_runs = sub.add_parser("runs", help="fit to recorded runs (run databases or CSV files)")
    p_runs.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING")
    _search_options(p_runs)
    p_runs.set_defaults(func=_runs)
    p_resume = sub.add_parser("resume", help="continue a stopped fit in DIR")
    p_resume.add_argument("dir", type=Path, metavar="DIR")
    p_resume.add_argument(
        "--budget", type=_positive_int, metavar="N", help="raise the budget to N evaluations"
    )
    _executor_options(p_resume)
    p_resume.set_defaults(func=_resume)
    p_end = sub.add_parser(
        "finish", help="end a stopped fit in DIR with the best plant found so far (plant.toml, report)"
    )
    p_end.add_argument("dir", type=Path, metavar="DIR")
    p_end.add_argument(
        "--no-sensitivity", action="store_true", help="skip the sensitivity ranking at the end"
    )
    _executor_options(p_end)
    p_end.set_defaults(func=_end)
    p_report = sub.add_parser("report", help="write a finished fit's report again from its folder DIR")
    p_report.add_argument("dir", type=Path, metavar="DIR")
    p_report.set_defaults(func=_report)
    p_ranges = sub.add_parser("ranges", help="the parameters a fit may move, with their physical ranges")
    p_ranges.add_argument("--json", action="store_true")
    p_ranges.set_defaults(func=_ranges)
    parser.set_defaults(func=lambda args: (parser.print_help(), EXIT_USAGE)[1])


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _options(args: argparse.Namespace, target: tuple[str, str]) -> Any:
    from bench.fit.optimise import SearchSettings
    from bench.fit.workflow import FitOptions

    if args.scheduler and args.workers is not None:
        raise UsageError("--workers sizes the local pool; a Dask cluster's size is its workers' own")
    base: dict[str, Any] = {}
    if args.base is not None:
        base = _base(args.base)
    settings = SearchSettings(seed=args.seed, popsize=args.popsize, maxiter=args.maxiter, budget=args.budget)
    return FitOptions(
        target=target,
        out=args.out,
        names=args.vary,
        layouts=args.layouts,
        narrow=dict(args.range or []),
        base=base,
        settings=settings,
        workers=args.workers,
        scheduler=args.scheduler,
        sensitivity=not args.no_sensitivity,
    )


def _base(text: str) -> dict[str, Any]:
    """``--base``: a plant parameter file, else a shipped preset's name."""
    from emulator import plant_preset, plant_preset_names

    path = Path(text)
    if path.is_file():
        return _plant_file(path)
    if text in plant_preset_names():
        return plant_preset(text)
    raise UsageError(
        f"--base {text}: no such file and no such preset (presets: {', '.join(plant_preset_names())})"
    )


def _plant_file(path: Path) -> dict[str, Any]:
    """A ``--plant-params`` file's tables (without ``kind``), checked as the emulator checks it."""
    import tomllib

    from emulator import check_plant_params

    try:
        data = (
            tomllib.loads(path.read_text(encoding="utf-8"))
            if path.suffix == ".toml"
            else json.loads(path.read_text())
        )
    except (OSError, ValueError) as exc:
        raise UsageError(f"plant file {path}: {exc}") from None
    kind = data.pop("kind", "nonlinear")
    if kind != "nonlinear":
        raise UsageError(f"plant file {path}: a fit moves the physical plant (kind nonlinear), not {kind!r}")
    try:
        check_plant_params(kind, data)
    except ValueError as exc:
        raise UsageError(f"plant file {path}: {exc}") from None
    return data


def _check_space(options: Any) -> None:
    from bench.fit.space import physical_dimensions

    try:
        physical_dimensions(options.names, layouts=options.layouts, narrow=options.narrow)
    except (KeyError, ValueError) as exc:
        raise UsageError(str(exc).strip("'\"")) from None
    from emulator import valve_layouts

    bad = [name for name in options.layouts or () if name not in valve_layouts()]
    if bad:
        raise UsageError(f"--layouts: no arrangement {', '.join(bad)} (known: {', '.join(valve_layouts())})")


def _finish(result: Any, args: argparse.Namespace) -> int:
    print(
        f"fit-plant: best loss {result.best.loss:.4g} after {result.evaluations} evaluations in "
        f"{result.wall_s / 60:.1f} min",
        file=sys.stderr,
    )
    if args.json:
        print_json(
            {
                "out": str(result.out),
                "plant_file": str(result.plant_file),
                "report": str(result.report_md),
                "evaluations": result.evaluations,
                "best_loss": result.best.loss,
                "wall_s": result.wall_s,
            }
        )
    else:
        print(f"plant: {result.plant_file}\nreport: {result.report_md}")
    return EXIT_OK


def _guarded(action: Any) -> int:
    return guarded(action, "the evaluations done are kept: 'pneumo-bench fit-plant resume DIR' continues")


def _paper(args: argparse.Namespace) -> int:
    def action() -> int:
        _use_plant_impl(args)
        from bench.fit.workflow import run_fit

        campaign = ""
        if args.campaign is not None:
            if not args.campaign.is_file():
                raise UsageError(f"campaign file {args.campaign} not found")
            campaign = str(args.campaign.resolve())
            from bench.campaign.loader import load_campaign

            try:
                load_campaign(args.campaign)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
        options = _options(args, ("paper", campaign))
        _check_space(options)
        return _finish(run_fit(options, _progress), args)

    return _guarded(action)


def _runs(args: argparse.Namespace) -> int:
    def action() -> int:
        _use_plant_impl(args)
        from bench.fit.recorded import RecordedTarget, RecordingError
        from bench.fit.workflow import run_fit

        paths = [str(p.resolve()) for p in args.recordings]
        try:
            RecordedTarget.from_paths(paths)
        except (RecordingError, OSError) as exc:
            raise UsageError(str(exc)) from None
        options = _options(args, ("recorded", json.dumps({"recordings": paths})))
        _check_space(options)
        return _finish(run_fit(options, _progress), args)

    return _guarded(action)


def _resume(args: argparse.Namespace) -> int:
    def action() -> int:
        _use_plant_impl(args)
        from bench.fit.workflow import load_state, run_fit

        options, space = load_state(args.dir)
        if args.budget is not None:
            options.settings = dataclasses.replace(options.settings, budget=args.budget)
        options.workers, options.scheduler = args.workers, args.scheduler
        return _finish(run_fit(options, _progress, resume=True, space=space), args)

    return _guarded(action)


def _end(args: argparse.Namespace) -> int:
    """``finish``: the search's budget becomes what the journal holds, so the search replays it and stops;
    the best candidate is then measured with the held-out figures and ranked as at a fit's end."""

    def action() -> int:
        _use_plant_impl(args)
        from bench.fit.optimise import Journal
        from bench.fit.workflow import load_state, run_fit

        options, space = load_state(args.dir)
        evaluated = len(Journal(args.dir).records)
        if evaluated == 0:
            raise UsageError(f"{args.dir}: no evaluation finished yet, nothing to finish with")
        options.settings = dataclasses.replace(options.settings, budget=evaluated)
        options.workers, options.scheduler = args.workers, args.scheduler
        if args.no_sensitivity:
            options.sensitivity = False
        return _finish(run_fit(options, _progress, resume=True, space=space), args)

    return _guarded(action)


def _report(args: argparse.Namespace) -> int:
    def action() -> int:
        from bench.fit.workflow import rebuild_report

        md, _ = rebuild_report(args.dir)
        print(f"report: {md}")
        return EXIT_OK

    return _guarded(action)


def _ranges(args: argparse.Namespace) -> int:
    from emulator import plant_param_ranges, valve_layouts

    rows = [
        {"name": r.name, "low": r.low, "high": r.high, "scale": r.scale, "source": r.source}
        for r in plant_param_ranges()
    ]
    if args.json:
        print_json({"ranges": rows, "layouts": list(valve_layouts())})
        return EXIT_OK
    for r in rows:
        print(f"{r['name']:40s} {r['low']:g} .. {r['high']:g} ({r['scale']})  {r['source']}")
    print(f"{'valves.layout':40s} one of {', '.join(valve_layouts())}")
    return EXIT_OK
