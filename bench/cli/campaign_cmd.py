"""``pneumo-bench campaign run|resume|check|report|list``: run the paper's experiments and report on them.

    pneumo-bench campaign run paper [--port URL] [--out DIR] [--mqtt URL]   # a built-in campaign, by name
    pneumo-bench campaign run my.toml                     # or a campaign file
    pneumo-bench campaign resume results/paper-20250101-120000
    pneumo-bench campaign check paper                     # validate only: nothing is contacted
    pneumo-bench campaign report results/paper-...        # rebuild report.md/html + summary.json
    pneumo-bench campaign list                            # the built-in campaigns
    pneumo-bench campaign kinds                           # the experiment kinds and their parameters

Without ``--port`` both columns run on the built-in emulator (linear plant for "simulation", nonlinear for
"experiment"); with ``--port`` the experiment column runs on the board there. Exit codes: 0 every run
completed, 1 a run failed or the device/link failed, 2 a bad campaign file or option (its plant parameters
included: checked before anything moves), 130 interrupted by Ctrl-C (the runs completed so far are kept;
``resume`` continues). The last line printed is the report's path (with ``--json``: one JSON object, and
nothing else on stdout).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.cli.common import EXIT_DEVICE_ERROR, EXIT_OK, EXIT_USAGE, build_options, fail, print_json, run
from bench.errors import EmulatorStartError, UsageError
from bench.launcher import use_firmware, use_plant_impl
from protocol.constants import DEFAULT_BAUD

if TYPE_CHECKING:
    from bench.campaign.layout import ResultsDir
    from bench.campaign.runner import CampaignResult
    from bench.campaign.schema import CampaignSpec

NAME = "campaign"
HELP = "run a campaign of experiments (e.g. the built-in 'paper') and write its report"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        NAME,
        help=HELP,
        description="Run, resume, check or re-report a campaign of experiments described in a TOML file, "
        "or one of the built-in campaigns by name ('campaign list').",
    )
    sub = parser.add_subparsers(dest="campaign_command", metavar="ACTION")

    p_run = sub.add_parser(
        "run", help="run a campaign (a built-in name or a file)", description="Run every experiment of FILE."
    )
    p_run.add_argument(
        "file", metavar="NAME|FILE", help="a built-in campaign's name (e.g. paper) or a TOML file"
    )
    p_run.add_argument(
        "--out", type=Path, metavar="DIR", help="results directory (default results/<name>-<time>/)"
    )
    p_run.add_argument(
        "--plant-params",
        type=Path,
        metavar="FILE",
        help="plant parameter file (docs/plant.md) for every emulated column of its plant kind; the "
        "columns' and experiments' own plant_params are merged over it (resume keeps it)",
    )
    _connection(p_run)
    p_run.set_defaults(func=_run)

    p_resume = sub.add_parser(
        "resume", help="continue a campaign at its first run not completed", description="Resume DIR."
    )
    p_resume.add_argument("dir", type=Path, metavar="DIR", help="results directory of an earlier run")
    _connection(p_resume)
    p_resume.set_defaults(func=_resume)

    p_check = sub.add_parser(
        "check",
        help="validate a campaign (nothing moves)",
        description="Validate a campaign file: its keys, experiment parameters, gain designs and the plant "
        "parameters the emulator would run with. Nothing is contacted.",
    )
    p_check.add_argument("file", metavar="NAME|FILE")
    p_check.add_argument("--json", action="store_true", help="print the runs as JSON")
    p_check.set_defaults(func=_check)

    p_report = sub.add_parser("report", help="rebuild the report of a results directory from its databases")
    p_report.add_argument("dir", type=Path, metavar="DIR")
    p_report.add_argument("--json", action="store_true", help="print the files written as JSON")
    p_report.set_defaults(func=_report)

    p_list = sub.add_parser("list", help="the built-in campaigns")
    p_list.add_argument("--json", action="store_true", help="print them as JSON")
    p_list.set_defaults(func=_list)

    p_kinds = sub.add_parser(
        "kinds",
        help="the experiment kinds a campaign may name: their parameters, units, ranges and defaults",
        description="Every experiment kind, what it does and its parameters (generated from the kinds).",
    )
    how = p_kinds.add_mutually_exclusive_group()
    how.add_argument("--json", action="store_true", help="print them as JSON")
    how.add_argument("--markdown", action="store_true", help="print the page docs/campaign-kinds.md")
    p_kinds.set_defaults(func=_kinds)
    parser.set_defaults(func=lambda args: _usage(parser))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return EXIT_USAGE


def _connection(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--port",
        metavar="URL",
        help="pyserial URL of the board for the experiment column (default: the built-in emulator)",
    )
    parser.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="baud rate (default %(default)s)")
    parser.add_argument("--mqtt", metavar="URL", help="also publish events and telemetry to this MQTT broker")
    parser.add_argument(
        "--dashboard",
        nargs="?",
        const="127.0.0.1:8050",
        metavar="HOST:PORT",
        help="also serve the live dashboard from this process (default 127.0.0.1:8050; URL on stderr); "
        "its page stays after the campaign, with the scorecard, until Ctrl-C",
    )
    parser.add_argument(
        "--dashboard-linger",
        type=float,
        default=None,
        metavar="S",
        help="with --dashboard: keep serving the finished campaign's page this many seconds "
        "(default: until Ctrl-C; 0: stop with the campaign)",
    )
    build_options(parser, "recorded in summary.json and each run")
    parser.add_argument("--json", action="store_true", help="print only a JSON summary on stdout")


def load_checked(
    text: str | Path,
    *,
    hardware: bool = False,
    plant_file: Path | None = None,
    plant_files: dict[str, Path] | None = None,
) -> CampaignSpec:
    """The campaign ``text`` names (a built-in name or a file), validated, its plant parameters included
    (UsageError); ``plant_file``: ``--plant-params`` (bench.campaign.plants); ``plant_files``: where the
    plant parameter files it names are (a results folder's copies)."""
    from bench.campaign.loader import load_campaign
    from bench.campaign.plants import with_plant_file
    from bench.campaigns import check_plants, resolve_campaign

    spec = load_campaign(resolve_campaign(text), plant_files=plant_files)
    if plant_file is not None:
        spec = with_plant_file(spec, plant_file, hardware=hardware)
    check_plants(spec, hardware=hardware)
    return spec


# --- actions ------------------------------------------------------------------------------------------
def _run(args: argparse.Namespace) -> int:
    from bench.campaign.layout import ResultsDir, default_out_dir

    try:
        spec = load_checked(args.file, hardware=args.port is not None, plant_file=args.plant_params)
        firmware = args.firmware or "python"
        use_firmware(firmware)
        plant_impl = args.plant_impl or "python"
        use_plant_impl(plant_impl)
        out = args.out if args.out is not None else default_out_dir(spec)
        results = ResultsDir.create(out, spec, args.port, args.plant_params, firmware, plant_impl)
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    except EmulatorStartError as exc:
        fail(str(exc))
        return EXIT_DEVICE_ERROR
    try:
        return run(_execute(spec, results, args))
    finally:
        # refused, busy or interrupted before any run recorded: no results folder left to refuse a retry
        results.discard_if_unused()


def _resume(args: argparse.Namespace) -> int:
    from bench.campaign.layout import ResultsDir

    try:
        results = ResultsDir.open(args.dir)
        port = args.port if args.port is not None else results.info().get("port")
        spec = load_checked(
            results.campaign_copy,
            hardware=port is not None,
            plant_file=results.plant_params_file(),
            plant_files=results.plant_files(),
        )
        recorded = str(results.info().get("firmware", "python"))
        if args.firmware is not None and args.firmware != recorded:
            raise UsageError(f"{results.root} ran on the {recorded} firmware: resume it on the same")
        use_firmware(recorded)
        recorded_impl = str(results.info().get("plant_impl", "python"))
        if args.plant_impl is not None and args.plant_impl != recorded_impl:
            raise UsageError(f"{results.root} ran on the {recorded_impl} plant: resume it on the same")
        use_plant_impl(recorded_impl)
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    except EmulatorStartError as exc:
        fail(str(exc))
        return EXIT_DEVICE_ERROR
    args.port = port
    return run(_execute(spec, results, args))


def _check(args: argparse.Namespace) -> int:
    try:
        spec = load_checked(args.file)
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    runs = [{"key": r.key, "device_s": r.plan().device_s} for r in spec.runs()]
    if args.json:
        print_json({"campaign": spec.name, "sha256": spec.sha256, "device_s": spec.device_s(), "runs": runs})
    else:
        for r in runs:
            print(f"{r['key']:<55} {r['device_s']:8.2f} s")
        print(f"{spec.name}: {len(runs)} runs, {spec.device_s():.1f} s of device time, valid")
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from bench.campaign.layout import ResultsDir
    from bench.campaign.loader import load_campaign
    from bench.campaign.runner import report_inputs
    from bench.report.build import build_report

    try:
        results = ResultsDir.open(args.dir)
        spec = load_campaign(results.campaign_copy, plant_files=results.plant_files())
    except UsageError as exc:
        fail(str(exc))
        return EXIT_USAGE
    files = build_report(report_inputs(spec, results, results.info().get("port")), results.root)
    for bad in files.unreadable:  # the report is built from the others and names it too
        print(f"warning: {bad.path}: not read ({bad.reason})", file=sys.stderr)
    _print_verdict(files, args.json)
    if args.json:
        print_json(
            {
                "report": str(files.markdown),
                "html": str(files.html),
                "summary": str(files.summary),
                "unreadable": [{"db": str(b.path), "reason": b.reason} for b in files.unreadable],
            }
        )
    else:
        print(files.markdown)
    return EXIT_OK


def _kinds(args: argparse.Namespace) -> int:
    from bench.campaign.kinds_reference import reference, render_markdown, render_text

    if args.json:
        print_json(reference())
    else:
        sys.stdout.write(render_markdown() if args.markdown else render_text())
    return EXIT_OK


def _list(args: argparse.Namespace) -> int:
    from bench.campaigns import builtin_campaigns, description

    found = {
        name: {"file": str(path), "description": description(path)}
        for name, path in builtin_campaigns().items()
    }
    if args.json:
        print_json({"campaigns": found})
    else:
        for name, info in found.items():
            print(f"{name:<12} {info['description']}")
            print(f"{'':<12} {info['file']}")
    return EXIT_OK


async def _execute(spec: Any, results: ResultsDir, args: argparse.Namespace) -> int:
    import asyncio

    from bench.campaign.runner import run_campaign
    from bench.recording import RecordStream

    stream = RecordStream()
    sink = None
    if args.mqtt:
        from bench.mqtt import MqttUrlError, TopicError, attach_mqtt

        try:
            sink = await attach_mqtt(args.mqtt)
        except (MqttUrlError, TopicError) as exc:
            fail(f"--mqtt {args.mqtt}: {exc}")
            return EXIT_USAGE
        stream.subscribe(sink.on_record, "mqtt")
    dashboard = None
    if args.dashboard is not None:
        from bench.dashboard.server import AddressError, CampaignDashboard

        try:
            dashboard = await CampaignDashboard.start(args.dashboard, stream, spec, results)
        except AddressError as exc:
            if sink is not None:
                await sink.close()
            fail(f"--dashboard {args.dashboard}: {exc}")
            return EXIT_USAGE
    try:
        progress = dashboard.progress(spec) if dashboard is not None else None
        campaign = run_campaign(
            spec, results, port=args.port, baudrate=args.baud, stream=stream, progress=progress
        )
        if sink is None:
            result = await campaign
        else:  # a broker that refuses the credentials is a mistake to stop at, not ride out
            from bench.mqtt import BrokerRefused

            try:
                result = await sink.publisher.unless_refused(campaign)
            except BrokerRefused as exc:
                if results.has_runs():
                    kept = f"the runs completed are kept ('pneumo-bench campaign resume {results.root}')"
                else:  # the folder is removed on the way out: the same command runs again into it
                    kept = "no run was recorded: run the same command again"
                fail(f"--mqtt: {exc}; {kept}")
                if dashboard is not None:
                    await asyncio.shield(dashboard.close())
                return EXIT_USAGE
    except BaseException:
        if dashboard is not None:
            await asyncio.shield(dashboard.close())
        raise
    finally:
        if sink is not None:
            await asyncio.shield(sink.close())
    _print_summary(result, args.json)
    if dashboard is not None:
        try:
            await dashboard.finish(result)
            await dashboard.linger(args.dashboard_linger)
        finally:
            await asyncio.shield(dashboard.close())
    return EXIT_DEVICE_ERROR if result.failures else EXIT_OK


def _print_verdict(files: Any, as_json: bool) -> None:
    """The report's tables and scorecard as text (bench.report.console), on stderr beside --json."""

    from bench.report.console import summary_lines

    for line in summary_lines(json.loads(files.summary.read_text())):
        print(line, file=sys.stderr if as_json else sys.stdout)


def _print_summary(result: CampaignResult, as_json: bool) -> None:
    speed = result.device_s / result.wall_s if result.wall_s > 0 else math.inf
    print(
        f"{result.runs_done} runs done, {result.runs_skipped} already complete, "
        f"{len(result.failures)} failed; "
        f"{result.device_s:.1f} s device time in {result.wall_s:.1f} s ({speed:.1f}x); "
        f"{result.samples} samples, {result.lost_samples} lost",
        file=sys.stderr,
    )
    for key, error in result.failures:
        print(f"FAILED {key}: {error}", file=sys.stderr)
    _print_verdict(result.report, as_json)
    if as_json:
        print_json(
            {
                "results": str(result.results.root),
                "report": str(result.report.markdown),
                "html": str(result.report.html),
                "summary": str(result.report.summary),
                "runs_done": result.runs_done,
                "runs_skipped": result.runs_skipped,
                "failures": [{"run": k, "error": e} for k, e in result.failures],
                "device_s": result.device_s,
                "wall_s": result.wall_s,
            }
        )
    else:
        print(f"report: {result.report.markdown}")
