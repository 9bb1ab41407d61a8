"""The dashboard's ASGI app (Starlette): one page, its static files, the websocket, the runs viewer's API.

Every route checks the session token and the Origin (:mod:`bench.dashboard.security`): ``/?token=...``
sets the token as a ``SameSite=Strict``, ``HttpOnly`` cookie and redirects to ``/`` (so the token leaves the
address bar), and everything after that - static files, the API, the websocket - is let in by the cookie.

One websocket connection per tab (:mod:`bench.dashboard.protocol`): a sender task builds and sends a frame
every :data:`bench.dashboard.protocol.FRAME_S`, the receiver applies the tab's hello, view changes,
commands and lease renewals. A slow page only slows its own sender; the hub never waits for it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import Awaitable, Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, Final

from starlette.applications import Starlette
from starlette.requests import HTTPConnection, Request
from starlette.responses import FileResponse, HTMLResponse, RedirectResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from bench.dashboard.api import Api
from bench.dashboard.commands import DashboardCommands
from bench.dashboard.hub import DashboardHub
from bench.dashboard.protocol import (
    FRAME_S,
    FRAMES_IN_FLIGHT,
    Ack,
    CommandRequest,
    FrameBuilder,
    Hello,
    ProtocolError,
    Renew,
    View,
    parse_message,
)
from bench.dashboard.security import TOKEN_COOKIE, TOKEN_PARAM, Guard

HELLO_TIMEOUT_S: Final = 10.0
POLICY_VIOLATION: Final = 1008
UNSUPPORTED_DATA: Final = 1003
"""Close code for a binary frame: the protocol is JSON text messages."""
STATIC: Final = resources.files("bench.dashboard") / "static"
STATIC_FILES: Final[dict[str, str]] = {
    **{f"{name}.js": "text/javascript" for name in ("main", "core", "plots", "live", "campaign", "runs")},
    "dashboard.css": "text/css",
    "vendor/uPlot.iife.min.js": "text/javascript",
    "vendor/uPlot.min.css": "text/css",
    "vendor/LICENSE-uPlot.txt": "text/plain",
}

REFUSED_PAGE: Final = (
    "<!doctype html><title>pneumo-bench dashboard</title><h1>Not allowed</h1>"
    "<p>Open the URL that <code>pneumo-bench dashboard</code> printed: it carries the session token "
    "(<code>?token=...</code>).</p>"
)

log = logging.getLogger(__name__)


class DashboardApp:
    """Builds the Starlette app around a hub, and the optional commands and runs folder."""

    def __init__(
        self,
        hub: DashboardHub,
        guard: Guard,
        *,
        commands: DashboardCommands | None = None,
        runs_path: str | None = None,
        report_dir: Path | None = None,
        on_startup: Sequence[Callable[[], Awaitable[None]]] = (),
    ) -> None:
        self.hub = hub
        self.guard = guard
        self.commands = commands
        self.runs_path = runs_path
        self.runs_root = _runs_root(runs_path)
        """The folder the runs viewer serves (the one of ``runs_path``, else where the dashboard started):
        nothing outside it is read, or said to exist."""
        self.port = guard.address.port
        """The port the server really listens on (set once bound, when the address said 0)."""
        self.report_dir = report_dir.resolve() if report_dir is not None else None
        """A campaign's results folder whose report ``/report/`` serves (None: no report here)."""
        self._startup = list(on_startup)
        self._tasks: list[asyncio.Task[None]] = []
        api = Api(self)
        self.app = Starlette(
            routes=[
                Route("/", self.index),
                Route("/favicon.ico", lambda request: Response(status_code=204)),
                Route("/static/{name:path}", self.static),
                Route("/api/runs", api.runs),
                Route("/api/run", api.run),
                Route("/api/csv", api.csv),
                Route("/api/live", api.live),
                Route("/report/{path:path}", api.report),
                WebSocketRoute("/ws", self.websocket),
            ],
            lifespan=self._lifespan,
        )

    @contextlib.asynccontextmanager
    async def _lifespan(self, app: Starlette) -> Any:
        self._tasks = [asyncio.create_task(start()) for start in self._startup]
        try:
            yield
        finally:
            for task in self._tasks:
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)

    # --- checks -------------------------------------------------------------------------------------------
    def allowed(self, conn: HTTPConnection) -> bool:
        origin_ok = self.guard.origin_ok(conn.headers.get("origin"), conn.headers.get("host"), self.port)
        return origin_ok and self.guard.token_ok(conn.query_params, conn.cookies)

    # --- HTTP ----------------------------------------------------------------------------------------------
    async def index(self, request: Request) -> Response:
        if not self.allowed(request):
            return HTMLResponse(REFUSED_PAGE, status_code=403)
        if TOKEN_PARAM in request.query_params:
            response: Response = RedirectResponse("/", status_code=303)
            response.set_cookie(TOKEN_COOKIE, self.guard.token, httponly=True, samesite="strict", path="/")
            return response
        return HTMLResponse((STATIC / "index.html").read_text(encoding="utf-8"))

    async def static(self, request: Request) -> Response:
        if not self.allowed(request):
            return Response("forbidden", status_code=403)
        name = request.path_params["name"]
        media = STATIC_FILES.get(name)
        if media is None:
            return Response("not found", status_code=404)
        with resources.as_file(STATIC / name) as path:
            return FileResponse(Path(path), media_type=media)

    # --- websocket -----------------------------------------------------------------------------------------
    async def websocket(self, ws: WebSocket) -> None:
        if not self.allowed(ws):
            await ws.close(code=POLICY_VIOLATION)  # before accept: the handshake is answered 403
            return
        await ws.accept()
        with contextlib.suppress(WebSocketDisconnect):
            await _Connection(self, ws).run()


class _Connection:
    def __init__(self, owner: DashboardApp, ws: WebSocket) -> None:
        self.owner = owner
        self.ws = ws
        self.hub = owner.hub
        self.commands = owner.commands
        self._send_lock = asyncio.Lock()
        self._tasks: set[asyncio.Task[None]] = set()
        self.tab = ""
        self.flow_control = False
        self.acked = 0
        self._acked = asyncio.Event()

    async def send(self, message: dict[str, Any]) -> None:
        text = json.dumps(message, separators=(",", ":"))
        async with self._send_lock:
            await self.ws.send_text(text)

    async def receive_text(self) -> str:
        """The page's next text message; a binary frame closes the connection (1003): the protocol is JSON
        text, and nothing but WebSocketDisconnect leaves here."""
        message = await self.ws.receive()
        if message["type"] == "websocket.disconnect":
            raise WebSocketDisconnect(message.get("code", 1000))
        text = message.get("text")
        if text is None:
            with contextlib.suppress(Exception):
                await self.send({"type": "error", "message": "binary frames are not part of this protocol"})
                await self.ws.close(code=UNSUPPORTED_DATA)
            raise WebSocketDisconnect(UNSUPPORTED_DATA)
        return str(text)

    async def run(self) -> None:
        try:
            first = await asyncio.wait_for(self.receive_text(), HELLO_TIMEOUT_S)
            hello = parse_message(first)
            if not isinstance(hello, Hello):
                raise ProtocolError("the first message must be a hello")
        except (ProtocolError, TimeoutError) as exc:
            with contextlib.suppress(Exception):
                await self.send({"type": "error", "message": str(exc) or "no hello in time"})
            await self.ws.close(code=POLICY_VIOLATION)
            return
        self.tab = hello.tab
        self.flow_control = hello.acks
        builder = FrameBuilder(self.hub, hello.view, hello.epoch, hello.cursors)
        await self.send(self._welcome(builder))
        sender = asyncio.create_task(self._frames(builder), name=f"dashboard frames {self.tab}")
        try:
            while True:
                text = await self.receive_text()
                try:
                    message = parse_message(text)
                except ProtocolError as exc:
                    await self.send({"type": "error", "message": str(exc)})
                    continue
                if isinstance(message, View):
                    builder.set_view(message)
                    await self.send(self._welcome(builder))
                elif isinstance(message, CommandRequest):
                    self._spawn(self._command(message))
                elif isinstance(message, Ack):
                    self.acked = max(self.acked, message.seq)
                    self._acked.set()
                elif isinstance(message, Renew):
                    if self.commands is not None:
                        self._spawn(self._renew())
                elif isinstance(message, Hello):
                    await self.send({"type": "error", "message": "hello is sent once per connection"})
        finally:
            sender.cancel()
            for task in list(self._tasks):
                task.cancel()
            await asyncio.gather(sender, *self._tasks, return_exceptions=True)

    def _welcome(self, builder: FrameBuilder) -> dict[str, Any]:
        commands = self.commands.describe() if self.commands is not None else {"enabled": []}
        return builder.welcome(tab=self.tab, commands=commands, runs_path=self.owner.runs_path)

    def _spawn(self, coro: Awaitable[None]) -> None:
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _frames(self, builder: FrameBuilder) -> None:
        loop = asyncio.get_running_loop()
        due = loop.time()
        while True:
            while self.flow_control and builder.seq - self.acked >= FRAMES_IN_FLIGHT:
                self._acked.clear()  # the page is behind: what accumulates goes in the next frame
                await self._acked.wait()
            frame, fills = builder.frame()
            await self.send(frame)
            backfill = self.hub.backfill
            for fill in fills:
                if backfill is None:
                    break
                bt = builder.bucket_ticks
                try:
                    rows = await asyncio.to_thread(backfill.buckets, fill.key, bt, list(fill.parts))
                except Exception as exc:  # the page then shows the range as a gap; the frames go on
                    log.warning("reading %s from the run database failed: %s", fill.key, exc)
                    continue
                await self.send({"type": "fill", "key": fill.key, "bucket_ticks": bt, "buckets": rows})
            due += FRAME_S
            now = loop.time()
            if due < now:
                due = now  # behind (a slow page): the next frame carries what accumulated, none is queued
            await asyncio.sleep(due - now)

    async def _command(self, request: CommandRequest) -> None:
        if self.commands is None:
            reply: dict[str, Any] = {
                "ok": False,
                "error": {
                    "code": "COMMANDS_DISABLED",
                    "register": None,
                    "message": "this dashboard was started without --enable-commands",
                },
            }
        else:
            reply = await self.commands.handle(self.tab, request.board, request.command, request.args)
        await self.send(
            {"type": "reply", "id": request.id, "board": request.board, "command": request.command, **reply}
        )

    async def _renew(self) -> None:
        assert self.commands is not None
        await self.commands.renew(self.tab)


def _runs_root(runs_path: str | None) -> Path:
    """The folder the viewer serves: ``--runs``' folder (a database's own folder), else the working one."""
    if runs_path:
        given = Path(runs_path).expanduser().resolve()
        return given if given.is_dir() else given.parent
    return Path.cwd().resolve()
