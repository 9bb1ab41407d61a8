"""One board on one plant, in process: register writes and fixture steps in, telemetry samples out.

The emulator's public replay API (docs/architecture.md names it the one way besides the launcher that the
bench uses the emulator's code). A :class:`Replay` is what ``python -m emulator`` runs behind its port, less
the port: the board's firmware (:class:`emulator.firmware.board.Board`, its power-up registers derived from
the plant's parameters as the emulator derives them) ticking a plant (:func:`emulator.plant.make_plant`), and
the simulation fixture's three settings (payload, clamp, supply) and its RESET. Time advances only by
:meth:`Replay.run`; nothing here reads a clock or does I/O, so a replay is deterministic: the same writes
at the same ticks give the same samples, bit for bit.

Tick semantics are the bridge's (emulator/bus/bridge.py): a write made before ``run`` applies from the next
tick on; tick k runs the board's control step on the sensors as they are, sends its duty to the valves and
advances the plant one sample; the sample of tick k is the board's telemetry sample of that step
(:class:`protocol.messages.BoardSample`, the fields the wire carries), taken with tick index k.

Use it to evaluate a plant many times without a process, a link or a store (the bench's plant fit does), or
to script an experiment in a test::

    replay = Replay(load_params("my_cylinder.toml"))
    replay.write({"POSITION_SETPOINT": 100.0, "MODE": 1})
    samples = replay.run(300)          # 3 s: tuple of (tick, BoardSample)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from emulator import PLANT_IMPL_ENV
from emulator.assembly import plant_register_defaults
from emulator.cplant import DEFAULT_PLANT_IMPL, make_plant_impl
from emulator.firmware.board import Board
from emulator.plant.base import Plant
from emulator.plant.params import params_from_mapping
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS, DeviceKind
from protocol.errors import RegisterError
from protocol.messages import BoardSample
from protocol.registers import by_name
from protocol.values import to_raw

Sample = tuple[int, BoardSample]
"""(tick, the board's telemetry sample of that tick)."""


class ReplayError(ValueError):
    """A write the board refused (bad register name, value out of range, a rule of the firmware)."""


class Replay:
    """A board at ``address`` on a new plant of ``kind`` built from ``params``: a parameter set, the tables
    of a ``--plant-params`` file as a mapping (validated as the emulator validates that file), or None for
    the default set.

    ``registers`` overrides the board's power-up values by name in engineering units (as a campaign's
    ``[device]`` table does); they are what :meth:`reset` returns to. ``seed`` seeds the plant's sensor noise.
    ``plant_impl`` chooses what integrates the physical plant (emulator.cplant.PLANT_IMPLS; None: what
    ``$PNEUMO_EMULATOR_PLANT_IMPL`` says, as for the emulator, else the Python reference); the two give the
    same samples bit for bit (benchmarks/bench_plant_impls.py), the C one several times faster.
    The host holds the board throughout: its watchdog is fed every tick, as a bench that owns the board
    feeds it (docs/protocol.md, "Ownership").
    """

    def __init__(
        self,
        params: Any = None,
        *,
        kind: str = "nonlinear",
        address: int = DEFAULT_ACTUATOR_ADDRESS,
        seed: int | None = 0,
        registers: Mapping[str, float] | None = None,
        plant_impl: str | None = None,
    ) -> None:
        if isinstance(params, Mapping):
            params = params_from_mapping({**params, "kind": kind})
        self.params = params
        """The plant's parameter set (None: the default)."""
        impl = plant_impl or os.environ.get(PLANT_IMPL_ENV) or DEFAULT_PLANT_IMPL
        self.plant: Plant = make_plant_impl(kind, params, seed=seed, impl=impl)
        raw = dict(plant_register_defaults(params)) if params is not None else {}
        raw.update(_raw(registers or {}))
        self.board = Board(address, registers=raw)
        self.board.observe(self.plant)
        self.tick = 0
        """Ticks run so far: the index of the next tick."""

    def reset(self) -> None:
        """The fixture's RESET: the plant back at rest in its construction state, the board at power-up."""
        self.plant.reset()
        self.board.reset()
        self.board.observe(self.plant)

    def write(self, values: Mapping[str, float]) -> None:
        """Write registers (engineering units by name; ``MODE`` as its integer code) atomically, effective
        from the next tick; :class:`ReplayError` when the board refuses them (nothing is written then)."""
        pairs = [(by_name(name, DeviceKind.ACTUATOR).address, raw) for name, raw in _raw(values).items()]
        issue = self.board.write(pairs)
        if issue is not None:
            raise ReplayError(f"the board refused {dict(values)}: {issue}")

    def read(self, name: str) -> int:
        """The raw value of register ``name`` as a read would return it now."""
        return self.board.read_raw(by_name(name, DeviceKind.ACTUATOR).address)

    def fixture(
        self, *, payload_kg: float | None = None, clamped: bool | None = None, supply_pa: float | None = None
    ) -> None:
        """The fixture's settings (None leaves one as it is), effective from the next tick."""
        if payload_kg is not None:
            self.plant.set_payload_kg(payload_kg)
        if clamped is not None:
            self.plant.set_clamped(clamped)
        if supply_pa is not None:
            self.plant.set_supply_pa(supply_pa)

    def run(self, ticks: int) -> list[Sample]:
        """Run ``ticks`` ticks; each one's (tick, sample)."""
        board, plant = self.board, self.plant
        out: list[Sample] = []
        append = out.append
        tick = self.tick
        for _ in range(ticks):
            board.feed_watchdog()
            board.tick(plant)
            append((tick, board.sample()))
            tick += 1
        self.tick = tick
        return out


def _raw(values: Mapping[str, float]) -> dict[str, int]:
    out: dict[str, int] = {}
    for name, value in values.items():
        try:
            out[name] = to_raw(name, value)
        except (RegisterError, KeyError, ValueError) as exc:
            raise ReplayError(f"register {name} = {value!r}: {exc}") from None
    return out
