"""The physical plant with its integrator in C (``emulator/cplant/src``), behind the Python plant's interface.

:class:`CPhysicalPlant` is a :class:`~emulator.plant.physical.PhysicalPlant` whose state lives in a C struct
and whose per-sample integration runs in C; everything else is the Python plant's own code, so the two
cannot drift apart: the parameters (one parameter set, the same flow paths of
:mod:`emulator.plant.paths`), the valve schedule (:func:`emulator.plant.valves.schedule`, computed once per
distinct duty and valve state and cached, as the Python plant does, here as the packed array C reads), the
sensor path (:class:`emulator.plant.sensors.SensorPath`, its seeded noise included) and the fixture calls.
The C code follows ``PhysicalPlant._integrate`` statement for statement, compiled without floating-point
contraction (:mod:`emulator.cplant.build`), so the two give the same samples to rounding
(``tests/plant/test_cplant_equivalence.py`` measures how close).
"""

from __future__ import annotations

import ctypes
import functools
from typing import Any, Final

from emulator.cplant.build import build_plant_library
from emulator.plant.flow import Orifice
from emulator.plant.physical import _SCHEDULE_CACHE_LIMIT, LARGE_STEP, PhysicalPlant, Substeps, clip_pwm
from emulator.plant.physical_params import PRESSURE_CEILING_FACTOR, PhysicalParams
from emulator.plant.valves import schedule

ABI: Final = 1
"""PN_PLANT_ABI of src/pn_plant.h that these mirrors describe."""
FRICTION_MODELS: Final = {"stribeck": 0}
"""The friction models the C plant has (src/pn_friction.c), by their ``friction.model`` name."""

_D = ctypes.c_double
_I = ctypes.c_int32


class COrifice(ctypes.Structure):
    _fields_ = [("k", _D), ("b", _D), ("inv_1mb", _D), ("b_lam", _D), ("g_lam", _D)]


class CParams(ctypes.Structure):
    """pn_plant_params (src/pn_plant.h)."""

    _fields_ = [
        *((name, _D) for name in ("a1", "a2", "ar", "stroke", "v01", "v02", "pa", "rho_a", "n_poly")),
        *((name, _D) for name in ("p_floor", "ceiling_factor", "large_step")),
        *((name, COrifice) for name in ("sup1", "exh1", "sup2", "exh2", "line1", "line2")),
        ("vline1", _D), ("vline2", _D), ("has_line1", _I), ("has_line2", _I),
        ("c_pis", _D), ("c_rod", _D), ("friction_model", _I), ("reserved", _I),
        *((name, _D) for name in ("breakaway", "c_visc", "coulomb", "stribeck_drop", "inv_stribeck")),
    ]  # fmt: skip


class CState(ctypes.Structure):
    """pn_plant_state (src/pn_plant.h)."""

    _fields_ = [
        *((name, _D) for name in ("x", "v", "m1", "m2", "ml1", "ml2")),
        ("stuck", _I), ("clamped", _I),
        *((name, _D) for name in ("inv_mass", "f_grav", "supply", "position_mm", "force_n")),
    ]  # fmt: skip


class UnsupportedPlant(ValueError):
    """A parameter set the C plant cannot run (a friction model it lacks)."""


@functools.cache
def plant_library() -> ctypes.CDLL:
    """The C plant, compiled on first use, its functions declared and its struct layout checked."""
    lib = ctypes.CDLL(str(build_plant_library()))
    lib.pn_plant_abi.restype = ctypes.c_int32
    lib.pn_plant_abi.argtypes = []
    lib.pn_plant_sizes.restype = ctypes.c_uint32
    lib.pn_plant_sizes.argtypes = []
    lib.pn_plant_integrate.restype = None
    # no argtypes: every call passes byref() structs, a ctypes array and an int, which ctypes hands over
    # as they are; converting them through declared argtypes costs a quarter of the call
    lib.pn_plant_outputs.restype = None
    lib.pn_plant_outputs.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    if lib.pn_plant_abi() != ABI:
        raise RuntimeError(f"the C plant's ABI is {lib.pn_plant_abi()}, these mirrors describe {ABI}")
    sizes = lib.pn_plant_sizes()
    mine = ctypes.sizeof(CParams) | ctypes.sizeof(CState) << 10 | (6 * 8) << 20
    if sizes != mine:
        raise RuntimeError(f"the C plant's struct sizes {sizes:#x} differ from the mirrors' {mine:#x}")
    return lib


def _orifice(o: Orifice | None) -> COrifice:
    return COrifice(0.0, 0.0, 0.0, 0.0, 0.0) if o is None else COrifice(o.k, o.b, o.inv_1mb, o.b_lam, o.g_lam)


def _state_field(name: str, kind: type = float) -> property:
    """A PhysicalPlant state attribute kept in the C struct instead (the Python plant's code reads and
    writes it unchanged)."""

    def get(self: CPhysicalPlant) -> Any:
        return kind(getattr(self._c_state, name))

    def put(self: CPhysicalPlant, value: Any) -> None:
        setattr(self._c_state, name, value)

    return property(get, put)


Plan = tuple[Any, int, int]
"""A cached sample: the packed substeps, their count, and the number of the valves' state after it."""


class CPhysicalPlant(PhysicalPlant):
    """The physical plant, its integration in C (module docstring); the same interface and results."""

    _x = _state_field("x")
    _v = _state_field("v")
    _m1 = _state_field("m1")
    _m2 = _state_field("m2")
    _ml1 = _state_field("ml1")
    _ml2 = _state_field("ml2")
    _stuck = _state_field("stuck", bool)
    _clamped = _state_field("clamped", bool)
    _inv_mass = _state_field("inv_mass")
    _gravity_force = _state_field("f_grav")
    _supply_pa = _state_field("supply")

    def __init__(self, params: PhysicalParams | None = None, seed: int | None = None) -> None:
        p = params if params is not None else PhysicalParams()
        if p.friction.model not in FRICTION_MODELS:
            raise UnsupportedPlant(
                f"the C plant has no friction model {p.friction.model!r} (it has "
                f"{', '.join(FRICTION_MODELS)}): run this plant with --plant-impl python"
            )
        self._lib = plant_library()
        self._c_state = CState()
        self._c_params: CParams | None = None
        self._plans: dict[tuple[int, int], Plan] = {}
        self._valve_states: list[tuple[Any, Any]] = []
        """The valves' states (PWM generator, armatures) met so far, by number: a sample's plan is cached
        by (duty, number), two small integers, not by the nested state tuples that would be hashed on
        every step."""
        self._valve_numbers: dict[tuple[Any, Any], int] = {}
        self._valve_state: int | None = None
        """The number of the valves' state now (None: look it up, after a reset)."""
        super().__init__(p, seed)

    def _fill_params(self) -> CParams:
        """The flat parameter struct, from the attributes PhysicalPlant derived from the parameter set."""
        f = self.friction
        stribeck = getattr(f, "stribeck_drop_n", 0.0), getattr(f, "inv_stribeck_m_s", 0.0)
        return CParams(
            self._a1, self._a2, self._ar, self._stroke_m, self._v01, self._v02, self._pa, self._rho_a,
            self._n, self._p_floor, PRESSURE_CEILING_FACTOR, LARGE_STEP,
            *(_orifice(o) for o in (self._supply_1, self._exhaust_1, self._supply_2, self._exhaust_2)),
            _orifice(self._line_1), _orifice(self._line_2), self._vline_1, self._vline_2,
            self._line_1 is not None, self._line_2 is not None, self._leak_piston, self._leak_rod,
            FRICTION_MODELS[self.params.friction.model], 0, f.breakaway_n, f.viscous_n_s_m,
            getattr(f, "coulomb_n", 0.0), *stribeck,
        )  # fmt: skip

    def _reset_state(self) -> None:
        if self._c_params is None:  # the first reset runs inside PhysicalPlant.__init__, after its set-up
            self._c_params = self._fill_params()
        super()._reset_state()
        self._valve_state = None
        self._lib.pn_plant_outputs(ctypes.byref(self._c_params), ctypes.byref(self._c_state))

    def _number(self, state: tuple[Any, Any]) -> int:
        """The number of a valves' state (a new one for a state not met before)."""
        number = self._valve_numbers.get(state)
        if number is None:
            if len(self._valve_states) >= _SCHEDULE_CACHE_LIMIT:  # bounded, as the Python plant's cache
                self._valve_states.clear()
                self._valve_numbers.clear()
                self._plans.clear()
                self._valve_state = None
            number = self._valve_numbers[state] = len(self._valve_states)
            self._valve_states.append(state)
        return number

    def _plan(self, u: int) -> Plan:
        """The packed substeps of one sample at duty ``u`` from the valves' state now (cached as the Python
        plant caches its schedules)."""
        current = self._valve_state
        if current is None:
            current = self._valve_state = self._number((self._pwm, self._armatures))
        plan = self._plans.get((u, current))
        if plan is None:
            steps, pwm, armatures = schedule(u, self._pwm, self._armatures, self._valves)
            packed = (ctypes.c_double * (6 * len(steps)))(*(float(x) for step in steps for x in step))
            after = self._number((pwm, armatures))
            if self._valve_state is None:  # the numbering started over: this state is new as well
                current = self._valve_state = self._number((self._pwm, self._armatures))
            if len(self._plans) >= _SCHEDULE_CACHE_LIMIT:
                self._plans.clear()
            plan = self._plans[(u, current)] = (packed, len(steps), after)
        return plan

    def step(self, pwm: int) -> None:
        """Hold ``pwm`` (clipped to -255..255) for one sample Ts and integrate the plant over it, in C."""
        packed, count, after = self._plan(clip_pwm(pwm))
        self._valve_state = after
        self._pwm, self._armatures = self._valve_states[after]
        self._lib.pn_plant_integrate(self._c_params_ref, self._c_state_ref, packed, count)
        self._time_s += self.ts_s
        self._sensors.sample(self._c_state.position_mm, self._c_state.force_n)

    def _integrate(self, steps: Substeps) -> None:
        """Advance the state over ``steps`` in C (what ``step`` does with a cached plan)."""
        packed = (ctypes.c_double * (6 * len(steps)))(*(float(x) for step in steps for x in step))
        self._lib.pn_plant_integrate(self._c_params_ref, self._c_state_ref, packed, len(steps))

    @functools.cached_property
    def _c_params_ref(self) -> Any:
        return ctypes.byref(self._c_params)  # type: ignore[arg-type]

    @functools.cached_property
    def _c_state_ref(self) -> Any:
        return ctypes.byref(self._c_state)

    @property
    def position_mm(self) -> float:
        """Rod position in mm (0 = fully retracted, stroke = fully extended)."""
        return self._c_state.position_mm

    @property
    def force_n(self) -> float:
        """Force the chamber pressures exert on the rod, F = P1 A1 - P2 A2 - Pa Ar (N)."""
        return self._c_state.force_n
