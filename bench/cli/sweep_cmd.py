"""``pneumo-bench sweep run|resume|report|check``: many emulated campaigns over plant, register and
gain-design variations, on this machine's cores or on a Dask cluster (docs/sweeps.md).

    pneumo-bench sweep run robustness [--workers N] [--out DIR]
    pneumo-bench sweep run robustness --scheduler tcp://HOST:8786
    pneumo-bench sweep resume results/sweeps/robustness-20250101-120000
    pneumo-bench sweep report results/sweeps/robustness-20250101-120000
    pneumo-bench sweep check robustness     # validate only: nothing runs
    pneumo-bench sweep list                 # the built-in sweeps

SWEEP is a sweep file or the name of a built-in one (``bench/campaigns/sweeps``).

Exit codes: 0 the sweep ran to its end (the failures of its tasks are results, in the report), 1 the nominal
run, the cluster or the link failed, 2 a bad sweep file or option or the ``sweep`` extra not installed
(nothing is written then), 130 interrupted (resume continues). This module imports neither Dask nor
pyarrow: ``pneumo-bench campaign`` does not need them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from bench.cli.common import EXIT_OK, EXIT_USAGE, build_options, guarded, print_json
from bench.errors import UsageError
from bench.launcher import use_firmware, use_plant_impl


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help="run many emulated campaigns over plant and gain variations (a sweep file) and report",
        description="Run, resume, report or check a sweep: a base campaign run once per sampled parameter "
        "set, on a local process pool or a Dask cluster.",
    )
    sub = parser.add_subparsers(dest="sweep_command", metavar="ACTION")

    p_run = sub.add_parser("run", help="run a sweep file", description="Run every task of SWEEP.")
    p_run.add_argument("file", metavar="SWEEP", help="sweep TOML file, or a built-in sweep's name")
    p_run.add_argument(
        "--out", type=Path, metavar="DIR", help="results directory (default results/sweeps/...)"
    )
    p_run.add_argument(
        "--max-tasks",
        type=_positive("tasks"),
        metavar="N",
        help="run only N of the sweep's points, spread evenly over them (a quick look; resume keeps it)",
    )
    build_options(p_run, "recorded in the sweep's manifest (resume runs the same) and its report")
    _executor_options(p_run)
    p_run.set_defaults(func=_run)

    p_resume = sub.add_parser(
        "resume", help="run the tasks of a sweep directory that have no row yet", description="Resume DIR."
    )
    p_resume.add_argument("dir", type=Path, metavar="DIR", help="results directory of a sweep")
    _executor_options(p_resume)
    p_resume.set_defaults(func=_resume)

    p_report = sub.add_parser("report", help="rebuild the report of a sweep directory from its rows")
    p_report.add_argument("dir", type=Path, metavar="DIR")
    p_report.add_argument("--json", action="store_true", help="print the files written as JSON")
    p_report.set_defaults(func=_report)

    p_check = sub.add_parser(
        "check", help="validate a sweep file (every point drawn and checked; nothing runs)"
    )
    p_check.add_argument("file", metavar="SWEEP", help="sweep TOML file, or a built-in sweep's name")
    p_check.add_argument("--json", action="store_true", help="print the points as JSON")
    p_check.set_defaults(func=_check)

    p_list = sub.add_parser("list", help="the built-in sweeps")
    p_list.add_argument("--json", action="store_true", help="print them as JSON")
    p_list.set_defaults(func=_list)
    parser.set_defaults(func=lambda args: _usage(parser))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return EXIT_USAGE


def _positive(what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number of {what}: {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"at least one of the {what}, got {value}")
        return value

    return parse


def _executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=_positive("workers"),
        metavar="N",
        help="local worker processes (default: every core)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="URL",
        help="send the tasks to the Dask cluster whose scheduler is at URL (tcp://HOST:PORT) instead",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary as the last line")


def _guarded(action: Callable[[], int]) -> int:
    return guarded(action, "the rows recorded are kept: 'pneumo-bench sweep resume DIR' continues")


def _require(args: argparse.Namespace) -> None:
    from bench.sweep.errors import require

    require("pyarrow")
    if getattr(args, "scheduler", None):
        require("distributed")
        if args.workers is not None:
            raise UsageError("--workers sizes the local pool; a Dask cluster's size is its workers' own")


def _executor_factory(args: argparse.Namespace) -> Callable[[], Any]:
    from bench.sweep.executors import DaskCluster, LocalPool

    if args.scheduler:
        return lambda: DaskCluster(args.scheduler)
    return lambda: LocalPool(args.workers)


def _progress(row: Mapping[str, Any], done: int, total: int) -> None:
    if row["status"] == "completed":
        verdict = "passed" if row["passed"] else f"not passed ({'; '.join(row['failed_criteria'])})"
    else:
        verdict = row["reason"]
    retried = f", {row['attempts']} attempts" if row["attempts"] > 1 else ""
    print(
        f"[{done}/{total}] task {row['index']} ({row['task_id'][:8]}): {row['status']}, {verdict}; "
        f"{row['device_s']:.1f} s device in {row['wall_s']:.1f} s{retried}",
        file=sys.stderr,
        flush=True,
    )


def _connect(args: argparse.Namespace) -> Any:
    """The executor, before anything is written (an unreachable cluster leaves no directory behind)."""
    executor = _executor_factory(args)()
    print(f"running on a {executor.description}", file=sys.stderr)
    for warning in executor.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    return executor


def _warn_nominal(directory: Any, args: argparse.Namespace) -> str | None:
    """Say first, on stdout (stderr with --json), when the nominal point fails the sweep's own criteria."""
    from bench.sweep.runner import nominal_verdict

    warning = nominal_verdict(directory.manifest().get("nominal", {}))
    if warning is not None:
        text = f"WARNING: the nominal point fails the sweep's own criteria. {warning}"
        print(text, file=sys.stderr if args.json else sys.stdout, flush=True)
    return warning


def _execute(directory: Any, executor: Any, args: argparse.Namespace) -> int:
    from bench.sweep.report import build_sweep_report
    from bench.sweep.runner import run_sweep

    warning = _warn_nominal(directory, args)
    try:
        outcome = run_sweep(directory, lambda: executor, _progress)
    except BaseException:
        executor.close()  # run_sweep closes it too once it has started it; closing twice does nothing
        raise
    files = build_sweep_report(directory)
    s = outcome.statuses
    counts = f"{s['completed']} completed, {s['failed']} failed, {s['timeout']} timed out"
    speed = (
        f"{outcome.device_s:.1f} s device time in {outcome.wall_s:.1f} s ({outcome.device_s_per_wall_s:.1f}x)"
    )
    print(
        f"{outcome.recorded} tasks run now, {outcome.skipped} already done, of {outcome.tasks}: {counts}, "
        f"{outcome.passed} passed; {speed}",
        file=sys.stderr,
    )
    if args.json:
        print_json(
            {
                "directory": str(directory.root),
                "report": str(files.markdown),
                "summary": str(files.summary),
                "tasks": outcome.tasks,
                "skipped": outcome.skipped,
                "recorded": outcome.recorded,
                "statuses": outcome.statuses,
                "passed": outcome.passed,
                "device_s": outcome.device_s,
                "wall_s": outcome.wall_s,
                "executor": outcome.executor,
                "nominal_passed": warning is None,
                "nominal_warning": warning,
            }
        )
    else:
        print(f"report: {files.markdown}")
    return EXIT_OK


def _run(args: argparse.Namespace) -> int:
    def action() -> int:
        from bench.sweep.layout import SweepDir, default_out_dir
        from bench.sweep.runner import prepare

        _require(args)
        from bench.campaigns.sweeps import resolve_sweep
        from bench.sweep.spec import load_sweep

        spec = load_sweep(resolve_sweep(args.file), max_tasks=args.max_tasks)
        out = args.out if args.out is not None else default_out_dir(spec)
        SweepDir.check_free(out)
        builds = (args.firmware or "python", args.plant_impl or "python")
        use_firmware(builds[0])  # refused or built here, before the nominal run and any worker
        use_plant_impl(builds[1])
        executor = _connect(args)
        try:
            of = "" if spec.tasks == spec.points else f" of its {spec.points} points (--max-tasks)"
            print(f"{spec.name}: {spec.tasks} tasks{of}; running the nominal campaign first", file=sys.stderr)
            directory = prepare(spec, out, builds)
        except BaseException:
            executor.close()
            raise
        return _execute(directory, executor, args)

    return _guarded(action)


def _resume(args: argparse.Namespace) -> int:
    def action() -> int:
        _require(args)
        from bench.sweep.layout import SweepDir

        directory = SweepDir.open(args.dir)
        return _execute(directory, _connect(args), args)

    return _guarded(action)


def _report(args: argparse.Namespace) -> int:
    def action() -> int:
        from bench.sweep.errors import require

        require("pyarrow")
        from bench.sweep.layout import SweepDir
        from bench.sweep.report import build_sweep_report

        files = build_sweep_report(SweepDir.open(args.dir))
        if args.json:
            print_json(
                {
                    "report": str(files.markdown),
                    "html": str(files.html),
                    "summary": str(files.summary),
                    "figures": [str(p) for p in files.figures],
                    "reruns": [str(p) for p in files.reruns],
                }
            )
        else:
            print(files.markdown)
        return EXIT_OK

    return _guarded(action)


def _check(args: argparse.Namespace) -> int:
    def action() -> int:
        from bench.campaigns.sweeps import resolve_sweep
        from bench.sweep.spec import load_sweep

        spec = load_sweep(resolve_sweep(args.file))
        if args.json:
            print_json(
                {
                    "sweep": spec.name,
                    "tasks": spec.tasks,
                    "task_device_s": spec.task_device_s(),
                    "timeout_s": spec.timeout_s,
                    "parameters": [p.name for p in spec.parameters],
                    "points": [list(v) for v in spec.design.values],
                    "seeds": list(spec.seeds),
                }
            )
        else:
            runs = f"{', '.join(spec.experiments)} on column {spec.column}"
            print(
                f"{spec.name}: {spec.tasks} tasks of {spec.task_device_s():.1f} s device time each ({runs}), "
                f"{len(spec.parameters)} parameters, {spec.sampler} sampler, valid"
            )
        return EXIT_OK

    return _guarded(action)


def _list(args: argparse.Namespace) -> int:
    from bench.campaigns.sweeps import builtin_sweeps

    sweeps = {name: str(path) for name, path in builtin_sweeps().items()}
    if args.json:
        print_json(sweeps)
    else:
        for name, path in sweeps.items():
            print(f"{name}  {path}")
    return EXIT_OK
