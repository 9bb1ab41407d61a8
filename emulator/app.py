"""The assembled emulator: the bridge (sans-I/O), its endpoints and the device clock on one asyncio loop.

Data path: bytes from a link -> the arbiter (:mod:`emulator.endpoints.arbiter`), which hands each whole
frame to ``Bridge.receive_bytes`` or answers it itself -> replies out at once; every tick the clock polls
the links (so frames that arrived are processed before the tick), runs ``Bridge.tick`` and sends the tick's
telemetry to the host that holds the bridge, and each observer's own stream to it. Links never block: a
full link drops telemetry and the app reports it with ``Bridge.note_telemetry_dropped``. The endpoints are
opened by URL (:mod:`emulator.endpoints.registry`: ``pty://``, ``tcp://``, ``rfc2217://`` ...), each
client of a listener one more link to the arbiter.

One host holds the bridge and any number observe (docs/protocol.md, "Ownership"): the link that commands
first holds it while it keeps speaking (HOST_HOLD_TIMEOUT_MS) and stays connected; the others' reads are
answered and their commands refused OTHER_HOST. Besides the endpoints it is given the emulator always opens
an observer endpoint on the loopback interface (``EndpointInfo.observe``): its clients watch (a telemetry
stream of their own, reads) and never command, so a monitor can watch boards that a program on the pty
holds.

Entry points:

- :func:`run` / :func:`run_blocking`: the command line's main loop (SIGINT/SIGTERM shut down cleanly:
  valves closed first, then the links, then the symlink);
- :class:`Emulator`: the same inside a running asyncio loop (``await start()``, ``await stop()``);
- :class:`EmulatorThread`: an emulator on its own thread and loop, for blocking clients in the same
  process (tests, notebooks): ``with EmulatorThread(config) as emu: serial.Serial(emu.info.pty)``.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from emulator.assembly import build_bridge
from emulator.config import EmulatorConfig
from emulator.devicetime import DeviceClock, wait_until
from emulator.devicetime.runner import Waiter
from emulator.devicetime.stamps import TickStamps
from emulator.endpoints import (
    Endpoint,
    EndpointError,
    Link,
    LinkOptions,
    TcpEndpoint,
    is_telemetry_frame,
    open_endpoint,
)
from emulator.endpoints.arbiter import HostArbiter, LinkOut
from protocol.constants import DeviceKind, FaultBit, Mode, TimeMode
from protocol.meta import package_version
from protocol.registers import by_address

SHUTDOWN_FLUSH_S: float = 0.2
"""On shutdown, how long the emulator waits for the links to take the last frames (safe-state replies)."""

log = logging.getLogger(__name__)

OBSERVER_HOST: str = "127.0.0.1"
"""The observer endpoint listens on the loopback interface only."""


T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class EndpointInfo:
    """Where the emulator can be reached, as printed on start (``--json``: :meth:`as_json`).

    ``endpoints`` maps each open endpoint's scheme to the URL a host opens (the pty's slave path, the
    TCP endpoint's ``socket://`` URL, ``rfc2217://...``); ``link`` is the pty's symlink, if any.
    """

    endpoints: dict[str, str]
    link: str | None
    boards: tuple[int, ...]
    plant: str
    speed: float | None
    seed: int
    observe: str | None = None
    plant_impl: str = "python"
    """What integrates the physical plant (``--plant-impl``)."""
    """The observer endpoint's URL: programs that only watch and read connect there."""
    pid: int = field(default_factory=os.getpid)
    version: str = field(default_factory=package_version)

    @property
    def pty(self) -> str | None:
        """The pty's slave path, if a pty is open."""
        return self.endpoints.get("pty")

    @property
    def tcp(self) -> str | None:
        """The TCP endpoint's ``socket://`` URL, if one listens."""
        return self.endpoints.get("tcp")

    @property
    def url(self) -> str:
        """The URL a host should open: the symlink, else the first endpoint opened."""
        return self.link or next(iter(self.endpoints.values()))

    def as_json(self) -> dict[str, Any]:
        """The JSON object of ``--json``: one key per scheme (``pty``, ``tcp`` always present), the
        ``endpoints`` map, the observer endpoint's URL, speed "max" for lockstep."""
        return {
            "pty": self.pty,
            "link": self.link,
            "tcp": self.tcp,
            **self.endpoints,
            "endpoints": dict(self.endpoints),
            "observe": self.observe,
            "url": self.url,
            "boards": list(self.boards),
            "plant": self.plant,
            "plant_impl": self.plant_impl,
            "speed": "max" if self.speed is None else self.speed,
            "seed": self.seed,
            "pid": self.pid,
            "version": self.version,
        }

    def describe(self) -> str:
        """Human-readable lines for the terminal."""
        lines = []
        for scheme, url in self.endpoints.items():
            shown = url + (f" (link {self.link})" if scheme == "pty" and self.link else "")
            lines.append(f"{scheme}: {shown}")
        if self.observe is not None:
            lines.append(f"observe: {self.observe} (monitor, get and programs that only watch)")
        speed = "max (lockstep)" if self.speed is None else f"{self.speed:g}x"
        boards = ", ".join(f"0x{a:02X}" for a in self.boards)
        plant = f"{self.plant} plant, {self.plant_impl} integrator"
        lines.append(f"boards: {boards} ({plant}, seed {self.seed}, speed {speed})")
        return "\n".join(lines)


def build_bridge_for(config: EmulatorConfig) -> Any:
    """The bridge, boards and plants the configuration describes (emulator.assembly.build_bridge)."""

    return build_bridge(
        config.boards,
        list(config.addresses),
        config.plant,
        config.seed,
        plant_params=config.plant_params,
        firmware=config.firmware,
        nv_store=config.nv_store,
        plant_impl=config.plant_impl,
    )


def initial_time_mode(config: EmulatorConfig) -> tuple[TimeMode, float]:
    """(TIME_MODE, speed factor) to start in: lockstep for "max", real time for 1, else accelerated."""
    if config.speed is None:
        return TimeMode.LOCKSTEP, 1.0
    if config.speed == 1.0:
        return TimeMode.REALTIME, 1.0
    return TimeMode.ACCELERATED, config.speed


class Emulator:
    """Bridge + endpoints + device clock. Use inside a running loop: ``await start()``, ``await stop()``."""

    def __init__(self, config: EmulatorConfig, bridge: Any = None, *, waiter: Waiter = wait_until) -> None:
        self.config = config
        self.bridge = bridge if bridge is not None else build_bridge_for(config)
        mode, speed = initial_time_mode(config)
        self.bridge.set_time_mode(int(mode), speed)
        if config.baud is not None:
            self.bridge.set_baud(config.baud)
        self.endpoints: list[Endpoint] = []
        self.arbiter = HostArbiter(
            self.bridge,
            _Devices(self.bridge),
            lambda frames: [is_telemetry_frame(frame) for frame in frames],
            now=lambda: self._now(),
        )
        self._now: Callable[[], float] = time.monotonic
        self._faults: tuple[int, int, int] = (0, 0, 0)
        self._known_faults: dict[int, int] = {}
        self.clock = DeviceClock(
            _ObservedTicks(self.bridge, self.arbiter),
            before_tick=self._before_tick,
            deliver=self._deliver,
            report_lateness=self._report_lateness,
            waiter=waiter,
            realtime_priority=config.realtime_priority,
        )
        self._clock_task: asyncio.Task[None] | None = None
        self._stamps = TickStamps(config.tick_stamps) if config.tick_stamps is not None else None
        self._stopped = asyncio.Event()
        self.info: EndpointInfo | None = None

    # ------------------------------------------------------------------ lifecycle
    async def start(self) -> EndpointInfo:
        """Open the endpoints and start device time; returns where the emulator listens."""
        config = self.config
        options = LinkOptions(seed=config.seed, baud=config.baud, latency_s=config.latency_ms / 1e3)
        announced: dict[str, str] = {}
        link: str | None = None
        try:
            for url in config.endpoint_urls:
                endpoint = open_endpoint(url, self._receive, options)
                endpoint.on_client_gone = self.arbiter.link_gone
                endpoint.on_baud_change = self._baud_change
                endpoint.open()
                self.endpoints.append(endpoint)
                announced.setdefault(endpoint.name, endpoint.device)
                link = link or endpoint.link
            # the observer endpoint is no URL of the configuration: always there, loopback, observers only
            observe = TcpEndpoint(self._receive, options, port=0, host=OBSERVER_HOST, observers_only=True)
            observe.open()
            observe.on_client_gone = self.arbiter.link_gone
            self.endpoints.append(observe)
        except (EndpointError, OSError):
            self._close_endpoints()
            raise
        self._clock_task = asyncio.get_running_loop().create_task(self._run_clock(), name="device-clock")
        self.info = EndpointInfo(
            endpoints=announced,
            link=link,
            observe=observe.url,
            boards=config.addresses,
            plant=config.plant,
            speed=config.speed,
            seed=config.seed,
            plant_impl=config.plant_impl,
        )
        return self.info

    async def stop(self) -> None:
        """Shut down safely: stop device time, close every valve (idle), flush, close the links."""
        if self._clock_task is not None:
            self._clock_task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):  # a clock failure is logged
                await self._clock_task
            self._clock_task = None
        self.bridge.safe_shutdown()
        self._dispatch()
        log.info("valves closed (all boards idle) at device tick %d", self.bridge.tick_count)
        await self._drain(SHUTDOWN_FLUSH_S)
        self._close_endpoints()
        if self._stamps is not None:
            self._stamps.close()
        self._stopped.set()

    async def wait_stopped(self) -> None:
        """Return once :meth:`stop` has finished."""
        await self._stopped.wait()

    def _close_endpoints(self) -> None:
        for endpoint in self.endpoints:
            endpoint.close()
        self.endpoints.clear()

    async def _drain(self, timeout_s: float) -> None:
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout_s
        while loop.time() < end and any(self._pending_bytes(e) for e in self.endpoints):
            await asyncio.sleep(timeout_s / 20)

    @staticmethod
    def _pending_bytes(endpoint: Endpoint) -> int:
        return endpoint.pending_bytes

    async def _run_clock(self) -> None:
        try:
            await self.clock.run()
        except asyncio.CancelledError:
            raise
        except Exception:
            log.exception("device clock failed; shutting down")
            self._stopped.set()
            raise

    # ------------------------------------------------------------------ data path
    def _receive(self, link: LinkOut | None, data: bytes) -> None:
        """Bytes from a host on ``link``: the arbiter serves, answers or refuses each frame; a lockstep
        clock is woken."""
        if link is None:
            return
        self.arbiter.receive(link, data)
        self._dispatch()
        self.clock.wake()

    def _baud_change(self, link: Link, baud: int) -> None:
        """A host set its line's bit rate (RFC 2217): the bridge's BAUD register takes it from a host that
        may command (it holds the bridge, or nobody does); an observer's rate stays its own line's."""
        if link.observer_only or self.arbiter.held_by_other(link):
            log.info("%s set %d baud: its own line only (it does not hold the bridge)", link.name, baud)
            return
        self.bridge.set_baud(baud)

    def _deliver(self) -> None:
        """After ticks: log fault changes, then send what the ticks produced."""
        self._log_fault_changes()
        self._dispatch()

    def _log_fault_changes(self) -> None:
        """Log every board's FAULTS bits as they latch and clear (stderr, through logging)."""
        known = self._known_faults
        for address, board in self.bridge.boards.items():
            faults = board.faults
            if faults != known.get(address, 0):
                previous = known.get(address, 0)
                known[address] = faults
                raised = FaultBit(faults & ~previous)
                cleared = FaultBit(previous & ~faults)
                if raised:
                    log.warning(
                        "board 0x%02X fault: %s (mode now %s)", address, raised.name, Mode(board.mode).name
                    )
                if cleared:
                    log.info("board 0x%02X fault cleared: %s", address, cleared.name)

    def _dispatch(self) -> None:
        """Send what the bridge has produced, and pick up new link-fault settings (they change only through
        frames the bridge has just served or SyncWrites a tick has just applied: both end here)."""
        faults = self.bridge.link_faults
        if faults != self._faults:
            self._apply_link_faults(faults)
        arbiter = self.arbiter
        before = arbiter.telemetry_dropped
        arbiter.dispatch()
        dropped = arbiter.telemetry_dropped - before
        if dropped:
            self.bridge.note_telemetry_dropped(dropped)

    def _apply_link_faults(self, faults: tuple[int, int, int]) -> None:
        self._faults = faults
        for endpoint in self.endpoints:
            endpoint.set_faults(*faults)
        log.warning("link faults now: drop %d ppm, bit errors %d ppm, added latency %d us", *faults)

    def _before_tick(self) -> None:
        for endpoint in self.endpoints:
            endpoint.poll_input()
        if self._stamps is not None:  # a benchmark's side channel: when this tick's samples are taken
            self._stamps.note(self.bridge.tick_count)

    def _report_lateness(self, last_s: float, max_s: float) -> None:
        self.bridge.set_tick_lateness(round(last_s * 1e6), round(max_s * 1e6))


class _Devices:
    """The observers' read-only view of the bridge and its bus (both firmwares offer it)."""

    def __init__(self, bridge: Any) -> None:
        self._bridge = bridge
        self._names: dict[int, str] = {}

    @property
    def tick_count(self) -> int:
        return int(self._bridge.tick_count)

    @property
    def boards(self) -> tuple[int, ...]:
        return tuple(self._bridge.board_addresses())

    def bridge_register(self, address: int) -> int:
        name = self._names.get(address)
        if name is None:
            name = self._names[address] = by_address(DeviceKind.BRIDGE, address).name
        return int(self._bridge.read_register(name))

    def transfer(self, address: int, tx: bytes) -> bytes | None:
        answer: bytes | None = self._bridge.bus.transfer(address, tx)
        return answer


class _ObservedTicks:
    """The bridge as the device clock drives it, with the observers' streams sampled after each tick."""

    def __init__(self, bridge: Any, arbiter: HostArbiter) -> None:
        self._bridge = bridge
        self._arbiter = arbiter

    @property
    def time_mode(self) -> int:
        return int(self._bridge.time_mode)

    @property
    def speed_factor(self) -> float:
        return float(self._bridge.speed_factor)

    @property
    def tick_count(self) -> int:
        return int(self._bridge.tick_count)

    def take_credit(self) -> bool:
        return bool(self._bridge.take_credit())

    def tick(self) -> None:
        self._bridge.tick()
        arbiter = self._arbiter
        if arbiter.any_streaming:
            arbiter.after_tick(self._bridge.tick_count - 1)


async def run(config: EmulatorConfig, on_ready: Callable[[EndpointInfo], None]) -> int:
    """Run until SIGINT or SIGTERM, then shut down safely; ``on_ready`` gets the endpoints once open."""
    emulator = Emulator(config)
    info = await emulator.start()
    loop = asyncio.get_running_loop()
    stop_requested = asyncio.Event()

    def request_stop(signum: int) -> None:
        # A repeated signal (e.g. one sent to the whole process group as well) changes nothing: the
        # shutdown is bounded (SHUTDOWN_FLUSH_S) and must not be cut short before the valves are closed.
        if not stop_requested.is_set():
            log.info("%s: shutting down", signal.Signals(signum).name)
            stop_requested.set()

    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, request_stop, signum)
    on_ready(info)
    waiters = [loop.create_task(stop_requested.wait()), loop.create_task(emulator.wait_stopped())]
    await asyncio.wait(waiters, return_when=asyncio.FIRST_COMPLETED)
    for waiter in waiters:
        waiter.cancel()
    clock_failed = not stop_requested.is_set()  # the clock stopped on its own: an error (logged)
    await emulator.stop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.remove_signal_handler(signum)
        if not clock_failed:
            # exiting on a signal: a repeated one (the process group signalled too, a launcher that
            # signals twice) must not kill the process while it writes its last log lines
            signal.signal(signum, signal.SIG_IGN)
    return 1 if clock_failed else 0


def run_blocking(config: EmulatorConfig, on_ready: Callable[[EndpointInfo], None]) -> int:
    """:func:`run` on a fresh event loop (the command line's entry)."""
    return asyncio.run(run(config, on_ready))


class EmulatorThread:
    """An :class:`Emulator` running on its own thread and event loop (for blocking clients in-process).

    ``start()`` returns once the endpoints are open; :meth:`call` runs a function on the emulator's loop
    (the only safe way to look at the bridge while it runs); ``stop()`` shuts down safely and joins.
    """

    def __init__(self, config: EmulatorConfig, bridge: Any = None) -> None:
        self.config = config
        self._bridge = bridge
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._emulator: Emulator | None = None
        self._ready: concurrent.futures.Future[EndpointInfo] = concurrent.futures.Future()
        self._stop: asyncio.Event | None = None
        self.info: EndpointInfo | None = None

    def start(self) -> EndpointInfo:
        """Start the thread; return the endpoints once they are open (raises what opening raised)."""
        self._thread = threading.Thread(target=self._main, name="emulator", daemon=True)
        self._thread.start()
        self.info = self._ready.result()
        return self.info

    @property
    def emulator(self) -> Emulator:
        """The running emulator (touch its state only through :meth:`call`)."""
        assert self._emulator is not None, "the emulator is not running"
        return self._emulator

    def call(self, function: Callable[[Emulator], T]) -> T:
        """Run ``function(emulator)`` on the emulator's loop and return its result."""
        assert self._loop is not None

        async def invoke() -> T:
            return function(self.emulator)

        return asyncio.run_coroutine_threadsafe(invoke(), self._loop).result()

    def stop(self) -> None:
        """Shut down safely (valves closed, links closed, symlink removed) and join the thread."""
        thread = self._thread
        if thread is not None and thread.is_alive() and self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
            thread.join()
        self._loop = None

    def __enter__(self) -> EmulatorThread:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def _main(self) -> None:
        asyncio.run(self._serve())

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        try:
            self._emulator = Emulator(self.config, self._bridge)
            info = await self._emulator.start()
        except BaseException as error:
            self._ready.set_exception(error)
            return
        self._ready.set_result(info)
        await self._stop.wait()
        await self._emulator.stop()
