"""Serving the dashboard with uvicorn inside the caller's event loop (the CLI's, or a running campaign's).

The socket is bound here, before serving, so a port in use is a clear error at once and ``:0`` yields the
port really taken. uvicorn's own signal handling is off: the command that embeds the server decides what
Ctrl-C means (the dashboard command stops cleanly, a campaign aborts its run as without a dashboard).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import sys
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

import uvicorn

from bench.dashboard.app import DashboardApp
from bench.dashboard.campaign import CampaignPanel, PanelProgress
from bench.dashboard.hub import DashboardHub
from bench.dashboard.protocol import MAX_MESSAGE_BYTES
from bench.dashboard.security import (
    TOKEN_ENV,
    TOKEN_PARAM,
    AddressError,
    Guard,
    HttpAddress,
    check_token,
    default_token_file,
    exposure_warning,
    parse_http_address,
    persisted_token,
)
from bench.recording import RecordStream

if TYPE_CHECKING:
    from bench.campaign.layout import ResultsDir
    from bench.campaign.runner import CampaignResult
    from bench.campaign.schema import CampaignSpec

STOP_TIMEOUT_S: Final = 3.0


class _EmbeddedServer(uvicorn.Server):
    """uvicorn without its signal handlers (the module doc says why)."""

    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        yield


def session_token(token_file: Path | None = None) -> str:
    """The token from :data:`bench.dashboard.security.TOKEN_ENV`, else the one kept in ``token_file``
    (default :func:`bench.dashboard.security.default_token_file`), created there the first time."""
    given = os.environ.get(TOKEN_ENV)
    if given:
        return check_token(given)
    return persisted_token(token_file if token_file is not None else default_token_file())


def bind(address: HttpAddress) -> socket.socket:
    """A listening TCP socket on ``address`` (raises :class:`AddressError` saying why it cannot)."""
    family = socket.AF_INET6 if ":" in address.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((address.host, address.port))
    except OSError as exc:
        sock.close()
        raise AddressError(f"cannot listen on {address.host}:{address.port}: {exc.strerror or exc}") from None
    sock.listen(128)
    sock.setblocking(False)
    return sock


@dataclass
class RunningDashboard:
    """A dashboard being served: its URL (with the token) and its app."""

    url: str
    address: HttpAddress
    app: DashboardApp
    warning: str | None


@contextlib.asynccontextmanager
async def serve(app: DashboardApp, address: HttpAddress) -> AsyncIterator[RunningDashboard]:
    """Serve ``app`` on ``address`` for the duration of the block (the server task runs in this loop)."""
    sock = bind(address)
    port = sock.getsockname()[1]
    bound = HttpAddress(address.host, port)
    app.port = port
    app.guard = Guard(app.guard.token, bound)
    config = uvicorn.Config(
        app.app,
        log_level="warning",
        access_log=False,
        ws="websockets-sansio",
        lifespan="on",
        ws_ping_interval=5.0,
        ws_ping_timeout=10.0,
        ws_max_size=MAX_MESSAGE_BYTES,  # a bigger frame closes its connection (1009), nothing else
    )
    server = _EmbeddedServer(config)
    task = asyncio.create_task(server.serve(sockets=[sock]), name="dashboard http")
    try:
        while not server.started:
            if task.done():
                task.result()  # raises what stopped it
                raise AddressError(f"the dashboard server on {address.host}:{port} did not start")
            await asyncio.sleep(0.01)
        url = f"http://{bound.url_host()}:{port}/?{TOKEN_PARAM}={app.guard.token}"
        yield RunningDashboard(url, bound, app, exposure_warning(bound))
    finally:
        server.should_exit = True
        try:
            await asyncio.wait_for(asyncio.shield(task), STOP_TIMEOUT_S)
        except (TimeoutError, Exception):
            server.force_exit = True
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
        sock.close()


class CampaignDashboard:
    """The view a running campaign serves (``campaign run --dashboard``): a hub and the campaign panel
    (:mod:`bench.dashboard.campaign`) subscribed to the campaign's record stream, served read only (the
    campaign holds its board: no commands), the campaign's results folder open in the runs viewer and its
    report served under ``/report/``. The URL goes to stderr (stdout's last line is the report's path).
    When the campaign is over the page stays, with the scorecard, until :meth:`linger` ends."""

    def __init__(
        self,
        stack: contextlib.AsyncExitStack,
        hub: DashboardHub,
        panel: CampaignPanel,
        running: RunningDashboard,
    ) -> None:
        self._stack = stack
        self.hub = hub
        self.panel = panel
        self.running = running

    @classmethod
    async def start(
        cls,
        http: str,
        stream: RecordStream,
        spec: CampaignSpec,
        results: ResultsDir,
        *,
        token_file: Path | None = None,
    ) -> CampaignDashboard:
        """Raises :class:`AddressError` for an address it cannot listen on, before the campaign starts."""
        address = parse_http_address(http)
        hub = DashboardHub(title=f"campaign {spec.name}")
        panel = CampaignPanel(spec, results.db_path)
        hub.panel = panel
        app = DashboardApp(
            hub,
            Guard(session_token(token_file), address),
            runs_path=str(results.root),
            report_dir=results.root,
        )
        stack = contextlib.AsyncExitStack()
        running = await stack.enter_async_context(serve(app, address))
        stream.subscribe(hub.on_record, "dashboard")
        stream.subscribe(panel.on_record, "campaign panel")
        if running.warning:
            print(running.warning, file=sys.stderr, flush=True)
        print(f"dashboard: {running.url}", file=sys.stderr, flush=True)
        return cls(stack, hub, panel, running)

    def progress(self, spec: CampaignSpec) -> PanelProgress:
        """The campaign's progress display, told to the panel as well."""
        return PanelProgress(self.panel, len(spec.runs()), spec.device_s())

    async def finish(self, result: CampaignResult) -> None:
        """The campaign is over: the panel shows its scorecard and the report's files."""
        await self.panel.settled()
        report = result.report
        files: dict[str, str] = {}
        summary = None
        if report is not None:
            root = result.results.root
            for name, path in (
                ("html", report.html),
                ("markdown", report.markdown),
                ("summary", report.summary),
            ):
                with contextlib.suppress(ValueError):
                    files[name] = "/report/" + path.relative_to(root).as_posix()
            summary = report.summary
        totals = {
            "runs_done": result.runs_done,
            "runs_skipped": result.runs_skipped,
            "failures": [{"run": k, "error": e} for k, e in result.failures],
            "device_s": round(result.device_s, 2),
            "wall_s": round(result.wall_s, 2),
            "samples": result.samples,
            "lost_samples": result.lost_samples,
        }
        self.panel.finished(summary, files, totals)

    async def linger(self, seconds: float | None) -> None:
        """Keep serving the finished campaign's page for ``seconds`` (None: until SIGINT or SIGTERM)."""
        if seconds is not None and seconds <= 0:
            return
        base = self.running.url.split("?", 1)[0]
        until = "Ctrl-C" if seconds is None else f"{seconds:g} s pass (or Ctrl-C)"
        print(f"dashboard: the campaign is over; its page stays at {base} until {until}", file=sys.stderr)
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        try:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), seconds)
        finally:
            for sig in (signal.SIGINT, signal.SIGTERM):
                with contextlib.suppress(Exception):
                    loop.remove_signal_handler(sig)

    async def close(self) -> None:
        await self._stack.aclose()
