"""Start the built-in emulator as a subprocess on a pty, for runs without hardware.

This is where the bench starts and reaches a running emulator (the plant fit, bench/fit, is the other
place: it runs the emulator's replay API in process, docs/architecture.md): through its command line, where
``python -m emulator --pty --json ...`` prints one JSON line with its endpoints as soon as they are
ready and the bench connects to the pty it names exactly as to a real board, and through the emulator's
public entry points for what must be known before anything starts (its plant kinds, the check of a plant
parameter set, the emulators running on this machine). Stopping is SIGTERM (the emulator closes its
valves and exits), a wait, then SIGKILL if it did not go.

Nothing of the emulator (nor asyncio) is imported until it is needed, so that the command line starts
quickly.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import signal
import sys
from collections.abc import AsyncIterator, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

from bench.errors import EmulatorStartError, UsageError

if TYPE_CHECKING:
    import asyncio

EMULATOR_MODULE: str = "emulator"
"""Module run with ``python -m`` to start the built-in emulator."""

PR_SET_PDEATHSIG: int = 1
"""prctl(2) option (linux/prctl.h): the signal the kernel sends the emulator when the bench dies."""

EMULATOR_START_TIMEOUT_S: float = 30.0
"""Longest wait for the emulator's JSON line (it imports numpy/scipy; a loaded CI machine is slow)."""

EMULATOR_STOP_TIMEOUT_S: float = 5.0
"""Wait after SIGTERM before the emulator is killed."""

PIPE_DRAIN_S: float = 1.0
"""After the emulator exited, how long to keep reading what is left in its stdout/stderr pipes."""

EMULATOR_STDERR_LINES: int = 50
"""Last lines of the emulator's stderr kept to explain a failure."""

DEFAULT_PLANT: str = "nonlinear"
DEFAULT_SPEED: str = "max"
DEFAULT_SEED: int = 0

EMULATOR_EXIT_USAGE: int = 2
"""The emulator's exit code for a bad option or configuration (a plant file it refuses, for one)."""


class EmulatorConfigError(EmulatorStartError, UsageError):
    """The emulator refused what it was asked to start with (a bad plant parameter file, a bad option)."""


class _PlantKinds(Sequence[str]):
    """The emulator's plant kinds, read from its public API on first use (not at import)."""

    def _kinds(self) -> tuple[str, ...]:
        from emulator import PLANT_KINDS

        return tuple(PLANT_KINDS)

    @overload
    def __getitem__(self, index: int) -> str: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[str]: ...
    def __getitem__(self, index: int | slice) -> str | Sequence[str]:
        return self._kinds()[index]

    def __len__(self) -> int:
        return len(self._kinds())

    def __iter__(self) -> Iterator[str]:
        return iter(self._kinds())

    def __contains__(self, value: object) -> bool:
        return value in self._kinds()

    def __repr__(self) -> str:
        return repr(self._kinds())


PLANTS: Sequence[str] = _PlantKinds()
"""Plant kinds the built-in emulator offers (``--plant``), as its public API states them."""


def plant_param_error(kind: str, overrides: Mapping[str, Any]) -> None:
    """The emulator's own check of a ``--plant-params`` file's tables: raises ``ValueError`` (its ``name`` the
    dotted parameter) where the emulator would refuse them; for a caller that blames the parameter itself."""
    from emulator import check_plant_params as check

    check(kind, overrides)


def plant_param_defaults(kind: str) -> dict[str, Any]:
    """The emulator's default plant parameters of ``kind``, as a ``--plant-params`` file lays them out."""
    from emulator import plant_param_defaults as defaults

    return defaults(kind)


def check_plant_params(plant: str, params: Mapping[str, Any], label: str) -> None:
    """Refuse (UsageError, naming ``label`` and the parameter) a plant parameter set the emulator would
    refuse: the emulator's own validation, run here before anything starts."""
    from emulator.config import ConfigError, check_plant_mapping

    try:
        check_plant_mapping(plant, params, label)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


def runtime_dir() -> Path:
    """The runtime folder where emulators announce themselves (and bench programs record the ports they
    hold, :mod:`bench.client.holders`)."""
    from emulator.cli import runtime_dir as folder

    return folder()


def _use_build(what: str, label: str, choice: str, choices: tuple[str, ...], prepare: Any, env: str) -> None:
    """``choice`` for every emulator this process starts from now on (and its workers'), through the
    emulator's environment variable ``env``, built here first by ``prepare``; UsageError naming ``choices``
    for another name, EmulatorStartError when it cannot be built."""
    if choice not in choices:
        raise UsageError(f"{what} must be one of {', '.join(choices)}, got {choice!r}")
    try:
        prepare(choice)
    except RuntimeError as exc:  # the emulator's CompilerMissing / BuildFailed: what to install, or why
        raise EmulatorStartError(f"the {choice} {label} cannot be built: {exc}") from exc
    os.environ[env] = choice


def use_firmware(firmware: str) -> None:
    """Every emulator started from now on runs ``firmware`` ("python", "c", "avr": the emulator's
    ``--firmware``), built first (:func:`_use_build`)."""
    from emulator import FIRMWARE_ENV, firmwares, prepare_firmware

    _use_build("firmware", "firmware", firmware, firmwares(), prepare_firmware, FIRMWARE_ENV)


def use_plant_impl(impl: str) -> None:
    """Every emulator started from now on integrates its physical plant with ``impl`` ("python" or "c":
    the emulator's ``--plant-impl``), built first (:func:`_use_build`)."""
    from emulator import PLANT_IMPL_ENV, plant_impls, prepare_plant_impl

    _use_build("plant implementation", "plant", impl, plant_impls(), prepare_plant_impl, PLANT_IMPL_ENV)


def running_emulators() -> list[dict[str, Any]]:
    """The emulators running on this machine as they announced themselves (their ``--json`` line), for
    ``pneumo-bench ports``; an emulator that died without saying so is left out."""
    from emulator.cli import running_emulators as announced

    return announced()


@dataclass
class EmulatorHandle:
    """A running built-in emulator: its endpoints (the JSON line it printed) and its process."""

    process: asyncio.subprocess.Process
    info: dict[str, Any]
    argv: list[str]
    _stderr_tail: collections.deque[str] = field(
        default_factory=lambda: collections.deque(maxlen=EMULATOR_STDERR_LINES)
    )
    _drainers: list[asyncio.Task[None]] = field(default_factory=list)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def url(self) -> str:
        """The pty path the bench connects to."""
        return str(self.info["pty"])

    @property
    def boards(self) -> list[int]:
        """Actuator board addresses the emulator reports (empty if it does not say)."""
        return [int(b, 0) if isinstance(b, str) else int(b) for b in self.info.get("boards", [])]

    @property
    def returncode(self) -> int | None:
        return self.process.returncode

    def stderr_tail(self) -> str:
        """The last lines the emulator wrote to stderr (for error messages)."""
        return "".join(self._stderr_tail)

    async def stop(self, timeout_s: float = EMULATOR_STOP_TIMEOUT_S) -> int:
        """SIGTERM, wait up to ``timeout_s``, then SIGKILL; return the exit code. Idempotent."""
        import asyncio

        if self.process.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self.process.send_signal(signal.SIGTERM)
            try:
                await asyncio.wait_for(self.process.wait(), timeout_s)
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    self.process.kill()
                await self.process.wait()
        # the pipes end with the process: let the drainers read the last lines, then stop them
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(asyncio.gather(*self._drainers, return_exceptions=True), PIPE_DRAIN_S)
        for task in self._drainers:
            task.cancel()
        await asyncio.gather(*self._drainers, return_exceptions=True)
        code = self.process.returncode
        assert code is not None
        return code


def emulator_argv(
    *, plant: str, boards: int, seed: int, speed: str | float, extra_args: Sequence[str] = ()
) -> list[str]:
    """The command line that starts the built-in emulator (validated: bad values raise UsageError)."""
    if plant not in PLANTS:
        raise UsageError(f"plant must be one of {', '.join(PLANTS)}; got {plant!r}")
    if not isinstance(boards, int) or isinstance(boards, bool) or boards < 1:
        raise UsageError(f"boards must be a positive integer, got {boards!r}")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise UsageError(f"seed must be an integer, got {seed!r}")
    if speed != "max" and not (isinstance(speed, int | float) and not isinstance(speed, bool) and speed > 0):
        raise UsageError(f"speed must be 'max' or a positive factor, got {speed!r}")
    return [
        sys.executable,
        "-m",
        EMULATOR_MODULE,
        "--pty",
        "--json",
        "--plant",
        plant,
        "--boards",
        str(boards),
        "--seed",
        str(seed),
        "--speed",
        str(speed),
        *extra_args,
    ]


def emulator_env() -> dict[str, str]:
    """The environment for the child: ours, plus this checkout on PYTHONPATH so that
    ``python -m emulator`` finds the same code as the bench when run from a source tree."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    if (Path(root) / EMULATOR_MODULE).is_dir():
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


async def _drain_lines(stream: asyncio.StreamReader, sink: collections.deque[str] | None) -> None:
    """Keep reading a child's pipe so the child never blocks on a full pipe."""
    while line := await stream.readline():
        if sink is not None:
            sink.append(line.decode(errors="replace"))


def _stop_with_parent() -> None:
    """In the child before exec: ask Linux to SIGTERM the emulator when the bench dies.

    The emulator runs in its own session (a Ctrl-C at the terminal reaches the bench, which then stops
    it in order), so a bench killed with SIGKILL would otherwise leave it running. Elsewhere than on
    Linux this does nothing.
    """
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)


async def launch_emulator(
    *,
    plant: str = DEFAULT_PLANT,
    boards: int = 1,
    seed: int = DEFAULT_SEED,
    speed: str | float = DEFAULT_SPEED,
    extra_args: Sequence[str] = (),
    start_timeout_s: float = EMULATOR_START_TIMEOUT_S,
) -> EmulatorHandle:
    """Start the emulator and wait for its JSON line; the caller must ``await handle.stop()``.

    Raises :class:`EmulatorStartError` with the emulator's stderr when it exits early, prints something
    that is not the expected JSON, or is not ready within ``start_timeout_s``; with
    :class:`EmulatorConfigError` (a usage error) when it refused its configuration.
    """
    import asyncio

    argv = emulator_argv(plant=plant, boards=boards, seed=seed, speed=speed, extra_args=extra_args)
    process = await asyncio.create_subprocess_exec(
        *argv,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        env=emulator_env(),
        start_new_session=True,
        preexec_fn=_stop_with_parent,
    )
    assert process.stdout is not None and process.stderr is not None
    handle = EmulatorHandle(process=process, info={}, argv=argv)
    handle._drainers.append(asyncio.create_task(_drain_lines(process.stderr, handle._stderr_tail)))
    try:
        line = await asyncio.wait_for(process.stdout.readline(), start_timeout_s)
    except asyncio.CancelledError:  # Ctrl-C while it starts: it must not outlive this wait
        await asyncio.shield(handle.stop())
        raise
    except TimeoutError:
        await handle.stop()
        raise EmulatorStartError(
            f"the built-in emulator printed nothing within {start_timeout_s:.0f} s "
            f"({' '.join(argv)}); its stderr:\n{handle.stderr_tail()}"
        ) from None
    if not line:  # end of output: the emulator exited before it was ready (bad option, bad plant file)
        with contextlib.suppress(TimeoutError):  # its own exit code says why: let it finish exiting
            await asyncio.wait_for(process.wait(), EMULATOR_STOP_TIMEOUT_S)
        code = await handle.stop()
        error = EmulatorConfigError if code == EMULATOR_EXIT_USAGE else EmulatorStartError
        raise error(
            f"the built-in emulator refused to start (exit code {code}; {' '.join(argv)}):\n"
            f"{handle.stderr_tail()}"
        )
    try:
        info = json.loads(line)
        if not isinstance(info, dict) or not isinstance(info.get("pty"), str):
            raise ValueError("no 'pty' in it")
    except ValueError as exc:
        code = await handle.stop()
        raise EmulatorStartError(
            f"the built-in emulator did not report a pty ({exc}; exit code {code}); "
            f"it printed {line.decode(errors='replace')!r}; its stderr:\n{handle.stderr_tail()}"
        ) from None
    handle.info = info
    handle._drainers.append(asyncio.create_task(_drain_lines(process.stdout, None)))
    wanted = chosen_plant_impl()
    if info.get("plant_impl", "python") != wanted:  # what campaign.json and the runs record must be true
        await handle.stop()
        raise EmulatorStartError(
            f"the built-in emulator integrates its plant in {info.get('plant_impl', 'python')!r}, "
            f"not the {wanted!r} this bench asked for ({' '.join(argv)})"
        )
    return handle


def chosen_plant_impl() -> str:
    """The plant implementation the emulators this process starts run (:func:`use_plant_impl`; "python"
    when nothing chose one)."""
    from emulator import PLANT_IMPL_ENV

    return os.environ.get(PLANT_IMPL_ENV) or "python"


@contextlib.asynccontextmanager
async def start_builtin_emulator(
    plant: str = DEFAULT_PLANT,
    boards: int = 1,
    seed: int = DEFAULT_SEED,
    speed: str | float = DEFAULT_SPEED,
    extra_args: Sequence[str] = (),
) -> AsyncIterator[tuple[str, EmulatorHandle]]:
    """``async with start_builtin_emulator(...) as (url, handle):`` a running emulator, stopped on exit."""
    handle = await launch_emulator(plant=plant, boards=boards, seed=seed, speed=speed, extra_args=extra_args)
    try:
        yield handle.url, handle
    finally:
        await handle.stop()
