"""The dashboard's HTTP API (read only, behind the token): recorded runs, live samples, a campaign's report.

- ``GET /api/runs?path=`` - the runs of a results folder or a run database (:func:`bench.dashboard.runs.
  list_runs`);
- ``GET /api/run?db=&run=&board=&points=&from_s=&to_s=`` - one run's recorded fields, decimated to
  ``points``, the window ``from_s..to_s`` of its time_s when given (a zoomed plot asks again and gets the
  samples themselves once the window holds fewer than ``points``);
- ``GET /api/csv?db=&run=&board=&from_s=&to_s=`` - those samples as ``pneumo-bench export --csv`` writes
  them, as a file download;
- ``GET /api/live?board=&from_tick=&to_tick=`` - a live board's samples still in the server's memory,
  timeline ticks ``from_tick..to_tick`` inclusive, at full resolution (a paused tile's cursor reads them);
- ``GET /report/PATH`` - a file of the campaign's report (``report.html``, its figures), when this
  dashboard serves a campaign.

Paths are confined to the folder the viewer was started on (:func:`bench.dashboard.runs.confine`): outside
it is answered 404, as missing. Bad parameters are answered 400 with what is wrong.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response

from bench.dashboard.decimate import COLUMNS, RAW_COLUMNS
from bench.dashboard.runs import (
    DEFAULT_POINTS,
    RunsError,
    RunsNotFound,
    confine,
    csv_window,
    list_runs,
    load_run,
)
from bench.mqtt.topics import TopicError, parse_board

if TYPE_CHECKING:
    from bench.dashboard.app import DashboardApp

MAX_RUN_ID: Final = 2**31 - 1
"""Largest run id the viewer asks a run database for (SQLite's rowid is 64-bit; runs number from 1)."""
MAX_LIVE_ROWS: Final = 100_000
"""Live samples one request returns at most (16 minutes of a board at 100 Hz)."""
REPORT_TYPES: Final[dict[str, str]] = {
    ".html": "text/html",
    ".md": "text/markdown",
    ".json": "application/json",
    ".png": "image/png",
    ".svg": "image/svg+xml",
    ".csv": "text/csv",
}
LIVE_COLUMNS: Final = ("tick", "rx_ms", *RAW_COLUMNS[2:])
"""The columns of a live sample row (bench.dashboard.decimate's, the receive time in ms)."""


def _int(text: str | None, name: str, low: int, high: int) -> int:
    try:
        value = int(text or "")
    except ValueError:
        raise RunsError(f"{name} must be an integer, got {text!r}") from None
    if not low <= value <= high:
        raise RunsError(f"{name} must be {low}..{high}, got {text}")
    return value


def _seconds(text: str | None, name: str) -> float | None:
    if text is None or text == "":
        return None
    try:
        value = float(text)
    except ValueError:
        raise RunsError(f"{name} must be a number of seconds, got {text!r}") from None
    if not math.isfinite(value):
        raise RunsError(f"{name} must be a finite number of seconds, got {text!r}")
    return value


def _window(request: Request) -> tuple[float, float] | None:
    first = _seconds(request.query_params.get("from_s"), "from_s")
    last = _seconds(request.query_params.get("to_s"), "to_s")
    if first is None and last is None:
        return None
    window = (-math.inf if first is None else first, math.inf if last is None else last)
    if window[0] > window[1]:
        raise RunsError(f"from_s {first} is after to_s {last}")
    return window


class Api:
    """The handlers (module doc), around the app that holds the hub, the guard and the folders."""

    def __init__(self, app: DashboardApp) -> None:
        self.app = app

    def _refused(self, request: Request) -> Response | None:
        return None if self.app.allowed(request) else JSONResponse({"error": "forbidden"}, status_code=403)

    async def runs(self, request: Request) -> Response:
        if (refused := self._refused(request)) is not None:
            return refused
        path = request.query_params.get("path") or self.app.runs_path
        if not path:
            return JSONResponse({"path": None, "kind": None, "runs": [], "unreadable": []})
        try:
            return JSONResponse(await asyncio.to_thread(list_runs, confine(self.app.runs_root, path)))
        except RunsNotFound as exc:
            return JSONResponse({"error": str(exc)}, status_code=404)
        except RunsError as exc:
            return JSONResponse({"error": str(exc)}, status_code=400)

    def _run_query(self, request: Request) -> tuple[Path, int, int | None]:
        q = request.query_params
        db = q.get("db")
        if not db:
            raise RunsError("db is required (a run database path)")
        path = confine(self.app.runs_root, db)
        run_id = _int(q.get("run"), "run", 1, MAX_RUN_ID)
        board = parse_board(q["board"]) if q.get("board") else None
        return path, run_id, board

    async def run(self, request: Request) -> Response:
        if (refused := self._refused(request)) is not None:
            return refused
        try:
            path, run_id, board = self._run_query(request)
            points = _int(request.query_params.get("points", str(DEFAULT_POINTS)), "points", 2, MAX_RUN_ID)
            window = _window(request)
            body = await asyncio.to_thread(load_run, path, run_id, board, points, window)
            return JSONResponse(body)
        except RunsNotFound as exc:
            return JSONResponse({"error": str(exc)}, status_code=404)
        except (RunsError, TopicError) as exc:
            return JSONResponse({"error": str(exc)}, status_code=400)

    async def csv(self, request: Request) -> Response:
        if (refused := self._refused(request)) is not None:
            return refused
        try:
            path, run_id, board = self._run_query(request)
            if board is None:
                raise RunsError("board is required (a CSV holds one board's samples)")
            first, last = _window(request) or (-math.inf, math.inf)
            text = await asyncio.to_thread(csv_window, path, run_id, board, first, last)
        except RunsNotFound as exc:
            return JSONResponse({"error": str(exc)}, status_code=404)
        except (RunsError, TopicError) as exc:
            return JSONResponse({"error": str(exc)}, status_code=400)
        name = f"{path.stem}-run{run_id}-0x{board:02X}.csv"
        return Response(
            text, media_type="text/csv", headers={"content-disposition": f'attachment; filename="{name}"'}
        )

    async def live(self, request: Request) -> Response:
        if (refused := self._refused(request)) is not None:
            return refused
        q = request.query_params
        key = q.get("board") or ""
        try:
            first = _int(q.get("from_tick"), "from_tick", 0, 2**53)
            last = _int(q.get("to_tick"), "to_tick", first, 2**53)
        except RunsError as exc:
            return JSONResponse({"error": str(exc)}, status_code=400)
        with self.app.hub.locked() as boards:
            buffer = boards.get(key)
            if buffer is None:
                return JSONResponse({"error": f"no board {key!r} here"}, status_code=404)
            rows = buffer.rows_between(first, last + 1)[:MAX_LIVE_ROWS].copy()
            held = (buffer.first_tick, buffer.last_tick)
        assert rows.shape[1] == COLUMNS
        wire: list[list[Any]] = rows.tolist()
        for row in wire:
            row[0] = int(row[0])
            row[1] = round(row[1] * 1000.0, 1)
        return JSONResponse({"board": key, "columns": LIVE_COLUMNS, "held": held, "rows": wire})

    async def report(self, request: Request) -> Response:
        if not self.app.allowed(request):
            return Response("forbidden", status_code=403)
        root = self.app.report_dir
        if root is None:
            return Response("this dashboard serves no campaign report", status_code=404)
        try:
            path = confine(root, request.path_params["path"] or "report.html")
        except RunsNotFound:
            return Response("not found", status_code=404)
        media = REPORT_TYPES.get(path.suffix)
        if media is None or not path.is_file():
            return Response("not found", status_code=404)
        return FileResponse(path, media_type=media)
