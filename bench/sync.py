"""A small synchronous facade over :class:`bench.client.BoardClient`, for scripts and notebooks.

    from bench.sync import SyncBoardClient
    with SyncBoardClient() as board:                 # no URL: starts the built-in emulator
        print(board.identify(0x10))
        board.claim([0x10])                          # hold it: its watchdog is fed from now on
        board.write(0x10, {"POSITION_SETPOINT": 120.0, "MODE": 2})
        board.configure_stream(1, [0x10])
        samples = board.collect(0x10, 200)           # 2 s of device time
        board.write(0x10, {"MODE": 0})
        board.release()

The async client runs on its own event loop in a background thread, so this works where an event loop
is already running (Jupyter) as well as in plain scripts. Every call blocks until the board answered.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Coroutine, Iterator, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

from bench.client import BoardClient, DeviceIdentity, TelemetrySample, TelemetryStats, TelemetryStream
from bench.errors import LinkClosed
from bench.launcher import DEFAULT_PLANT, DEFAULT_SEED, DEFAULT_SPEED, EmulatorHandle
from bench.workflows.session import EmulatorOptions, SessionOptions, open_session
from protocol.constants import DEFAULT_BAUD, TimeMode

T = TypeVar("T")


class SyncBoardClient:
    """Blocking twin of :class:`BoardClient`. With ``url=None`` it starts (and later stops) the built-in
    emulator with ``plant``, ``boards``, ``seed``, ``speed`` and ``plant_params``
    (:func:`bench.workflows.session.open_session`)."""

    def __init__(
        self,
        url: str | None = None,
        *,
        baudrate: int = DEFAULT_BAUD,
        plant: str = DEFAULT_PLANT,
        boards: int = 1,
        seed: int = DEFAULT_SEED,
        speed: str | float = DEFAULT_SPEED,
        plant_params: Path | str | None = None,
        **client_options: Any,
    ) -> None:
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="bench-sync-loop", daemon=True)
        self._thread.start()
        self._session = contextlib.AsyncExitStack()
        self.emulator: EmulatorHandle | None = None
        options = SessionOptions(
            port=url,
            baudrate=baudrate,
            emulator=EmulatorOptions(
                plant=plant, boards=boards, seed=seed, speed=speed, plant_params=plant_params
            ),
        )
        try:
            self.client: BoardClient = self._run(self._open(options, client_options))
        except BaseException:
            self._stop_loop()
            raise

    async def _open(self, options: SessionOptions, client_options: dict[str, Any]) -> BoardClient:
        session = await self._session.enter_async_context(open_session(options, **client_options))
        self.emulator = session.emulator
        return session.client

    def _run(self, coro: Coroutine[Any, Any, T]) -> T:
        if not self._thread.is_alive():
            coro.close()
            raise LinkClosed("the synchronous client is closed")
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result()

    # --- lifecycle ------------------------------------------------------------------------------------
    def close(self) -> None:
        """Close the link (and stop the built-in emulator); idempotent."""
        if not self._thread.is_alive():
            return
        self._run(self._session.aclose())
        self._stop_loop()

    def _stop_loop(self) -> None:
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join()
        self._loop.close()

    def __enter__(self) -> SyncBoardClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def url(self) -> str | None:
        return self.client.url

    # --- the client's calls, blocking -----------------------------------------------------------------
    def identify(self, address: int) -> DeviceIdentity:
        return self._run(self.client.identify(address))

    def read(self, address: int, names: Sequence[str]) -> dict[str, float | int]:
        return self._run(self.client.read(address, names))

    def read_raw(self, address: int, names: Sequence[str]) -> dict[str, int]:
        return self._run(self.client.read_raw(address, names))

    def write(self, address: int, values: Mapping[str, float]) -> int:
        return self._run(self.client.write(address, values))

    def write_raw(self, address: int, values: Mapping[str, int]) -> int:
        return self._run(self.client.write_raw(address, values))

    def snapshot(self, address: int) -> dict[str, float | int]:
        return self._run(self.client.snapshot(address))

    def sync_write(self, writes: Mapping[int, Mapping[str, float]], at_tick: int = 0) -> int:
        return self._run(self.client.sync_write(writes, at_tick))

    def configure_stream(self, period_ticks: int, addresses: Sequence[int]) -> int:
        return self._run(self.client.configure_stream(period_ticks, addresses))

    def device_tick(self) -> int:
        return self._run(self.client.device_tick())

    def set_time_mode(self, mode: TimeMode, speed: float | None = None) -> None:
        self._run(self.client.set_time_mode(mode, speed))

    def grant_ticks(self, n: int) -> int:
        return self._run(self.client.grant_ticks(n))

    def run_until_tick(self, tick: int) -> int:
        return self._run(self.client.run_until_tick(tick))

    def claim(self, boards: Sequence[int], owner: str = "this host", *, lease_s: float | None = None) -> None:
        """Hold the boards (:meth:`BoardClient.claim`): their watchdogs are fed while this client is open, a
        board in an active mode keeps running between calls; :meth:`release` (or :meth:`close`) lets go."""
        self._run(self.client.claim(boards, owner, lease_s=lease_s))

    def release(self, boards: Sequence[int] | None = None, owner: str = "this host") -> list[int]:
        """Stop holding ``owner``'s boards (None: all); they go idle within their watchdog time."""
        return self._run(self.client.release(boards, owner))

    @property
    def held_boards(self) -> tuple[int, ...]:
        return self.client.held_boards

    def fixture_present(self) -> bool:
        return self._run(self.client.fixture_present())

    def set_payload_kg(self, board: int, kg: float) -> int:
        return self._run(self.client.set_payload_kg(board, kg))

    def set_clamped(self, board: int, clamped: bool) -> int:
        return self._run(self.client.set_clamped(board, clamped))

    def telemetry_stats(self) -> TelemetryStats:
        return self._run(_value(self.client.telemetry_stats))

    # --- telemetry ------------------------------------------------------------------------------------
    def telemetry(
        self, address: int, *, max_samples: int | None = None, timeout_s: float | None = None
    ) -> Iterator[TelemetrySample]:
        """Iterate ``address``'s samples as they arrive (stops after ``max_samples``; ``TimeoutError``
        when none comes for ``timeout_s``)."""
        stream: TelemetryStream = self._run(_value(self.client.telemetry, address))
        try:
            count = 0
            while max_samples is None or count < max_samples:
                try:
                    yield self._run(stream.get(timeout_s))
                except StopAsyncIteration:
                    return
                count += 1
        finally:
            if self._thread.is_alive():
                self._loop.call_soon_threadsafe(stream.close)

    def collect(self, address: int, n: int, *, timeout_s: float | None = None) -> list[TelemetrySample]:
        """The next ``n`` samples of ``address``. In lockstep the needed ticks are granted (one sample
        per stream period); elsewhere this waits for them."""
        return self._run(self._collect(address, n, timeout_s))

    async def _collect(self, address: int, n: int, timeout_s: float | None) -> list[TelemetrySample]:
        samples: list[TelemetrySample] = []
        async with self.client.telemetry(address, capacity=max(n, 1)) as stream:
            if self.client.time_mode is TimeMode.LOCKSTEP:
                period = max(self.client.stream_period_ticks, 1)
                await self.client.grant_ticks(n * period)
            while len(samples) < n:
                samples.append(await stream.get(timeout_s))
        return samples


async def _value(function: Any, *args: Any) -> Any:
    """Run a plain function on the client's loop (the client is not thread-safe)."""
    return function(*args)
