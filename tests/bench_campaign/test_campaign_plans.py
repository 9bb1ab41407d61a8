"""Experiment plans: what happens at which device tick, for each kind of the paper's set."""

from __future__ import annotations

import pytest

from bench.experiments.kinds import KINDS
from bench.experiments.params import ParamError, check_params, seconds_to_ticks
from bench.experiments.plan import Fixture, Plan, Record, Write
from protocol.constants import ExcitationKind, Mode


def plan_of(kind: str, **given: object) -> Plan:
    k = KINDS[kind]
    params, _ = check_params(k.params, given, "")
    k.check(params)
    return k.build(params)


def writes(plan: Plan) -> list[tuple[int, dict]]:
    return [(s.tick, dict(s.values)) for s in plan.steps if isinstance(s, Write)]


def fixtures(plan: Plan) -> list[tuple[int, float | None, bool | None]]:
    return [(s.tick, s.payload_kg, s.clamped) for s in plan.steps if isinstance(s, Fixture)]


def test_position_step_holds_the_start_then_steps_inside_the_record_window() -> None:
    plan = plan_of("position_step", start_mm=50.0, target_mm=150.0, pre_s=1.0, duration_s=4.0, settle_s=2.0)
    assert plan.record == Record(200, 400)
    assert writes(plan) == [
        (0, {"POSITION_SETPOINT": 50.0, "MODE": int(Mode.POSITION)}),
        (300, {"POSITION_SETPOINT": 150.0}),
    ]
    assert fixtures(plan) == [(0, 0.0, False)]
    assert plan.end_tick == 600
    assert plan.device_s == pytest.approx(6.0)


def test_position_multistep_steps_every_hold() -> None:
    plan = plan_of("position_multistep", start_mm=50.0, levels_mm=[100.0, 60.0, 120.0], hold_s=2.0, pre_s=0.5)
    assert [t for t, w in writes(plan)[1:]] == [250, 450, 650]
    assert [w["POSITION_SETPOINT"] for _, w in writes(plan)[1:]] == [100.0, 60.0, 120.0]
    assert plan.record == Record(200, 650)


def test_force_step_clamps_the_rod_before_force_control_and_releases_it_at_zero_force() -> None:
    plan = plan_of("force_step", clamp_mm=100.0, target_n=60.0, pre_s=1.0, duration_s=3.0, settle_s=1.0)
    assert fixtures(plan) == [(0, 0.0, False), (100, None, True), (500 + 50, None, False)]
    w = writes(plan)
    assert w[1] == (100, {"FORCE_SETPOINT": 0.0, "MODE": int(Mode.FORCE)})
    assert w[2] == (300, {"FORCE_SETPOINT": 60.0})
    assert w[3] == (500, {"FORCE_SETPOINT": 0.0, "MODE": int(Mode.FORCE)})  # before the release at 550
    assert plan.record == Record(200, 300)


def test_compliance_is_entered_where_the_rod_is_then_its_target_steps() -> None:
    plan = plan_of("compliance", start_mm=50.0, target_mm=100.0, ks_n_per_mm=2.0, pre_s=1.0, duration_s=5.0)
    w = writes(plan)
    assert w[1] == (200, {"KS": 2.0, "KI": 0.1, "POSITION_SETPOINT": 50.0, "MODE": int(Mode.COMPLIANCE)})
    assert w[2] == (500, {"POSITION_SETPOINT": 100.0})
    assert plan.record == Record(400, 500)


def test_compliance_mass_hangs_the_mass_and_removes_it_at_the_stated_times() -> None:
    plan = plan_of(
        "compliance_mass",
        target_mm=100.0,
        ks_n_per_mm=0.5,
        ki=0.1,
        apply_s=2.0,
        remove_s=12.0,
        duration_s=18.0,
    )
    start = plan.record.tick
    assert fixtures(plan)[1:] == [(start + 200, 3.0, None), (start + 1200, 0.0, None)]
    compliance = [w for _, w in writes(plan) if w.get("MODE") == int(Mode.COMPLIANCE)]
    assert compliance == [{"KS": 0.5, "KI": 0.1, "POSITION_SETPOINT": 100.0, "MODE": int(Mode.COMPLIANCE)}]


def test_identification_plans_use_the_boards_generator() -> None:
    square = plan_of("ident_square", start_mm=100.0, period_s=0.5, amplitude_pwm=80, duration_s=10.0)
    on = writes(square)[1][1]
    assert on["EXC_KIND"] == int(ExcitationKind.SQUARE) and on["SQUARE_PERIOD"] == 50
    assert on["MODE"] == int(Mode.EXCITATION)
    prbs = plan_of("ident_prbs", clamp_mm=100.0, seed=0x1AC, bits=10, duration_s=10.0)
    on = writes(prbs)[1][1]
    assert on["EXC_KIND"] == int(ExcitationKind.PRBS) and on["PRBS_SEED"] == 0x1AC
    assert (prbs.record.tick, None, True) in fixtures(prbs)


def test_plans_refuse_steps_out_of_order() -> None:
    with pytest.raises(ValueError, match="tick order"):
        Plan("x", (Write(5, {}), Write(2, {})), Record(0, 10))


def test_times_must_be_on_the_tick_grid() -> None:
    assert seconds_to_ticks(18.0) == 1800
    assert seconds_to_ticks(0.07) == 7
    with pytest.raises(ParamError, match="whole number"):
        seconds_to_ticks(0.015, "hold_s")


def test_every_kind_declares_units_and_docs_for_its_parameters() -> None:
    for kind in KINDS.values():
        for spec in kind.params.values():
            assert spec.unit and spec.doc, (kind.name, spec.name)
