"""The campaign's ``ident_square`` experiment: ``high_fraction`` sets SQUARE_HIGH_TICKS, 0 (the default) the
board's symmetric wave."""

from __future__ import annotations

import pytest

from bench.experiments.kinds import KINDS
from bench.experiments.params import ParamError, check_params
from bench.experiments.plan import Plan, Write
from protocol.constants import Mode

BASE = {"start_mm": 100.0, "period_s": 0.7, "amplitude_pwm": 255, "duration_s": 7.0}


def _plan(**given: object) -> Plan:
    kind = KINDS["ident_square"]
    params, _ = check_params(kind.params, {**BASE, **given}, "")
    kind.check(params)
    return kind.build(params)


def _excite(plan: Plan) -> dict:
    return next(
        dict(s.values) for s in plan.steps if isinstance(s, Write) and s.values.get("MODE") == Mode.EXCITATION
    )


def test_default_is_the_symmetric_wave() -> None:
    on = _excite(_plan())
    assert (on["SQUARE_PERIOD"], on["SQUARE_HIGH_TICKS"]) == (70, 0)


@pytest.mark.parametrize(("fraction", "high"), [(0.449, 31), (0.5, 35), (0.02, 1), (0.98, 69)])
def test_high_fraction_sets_the_high_ticks_of_the_period(fraction: float, high: int) -> None:
    on = _excite(_plan(high_fraction=fraction))
    assert (on["SQUARE_PERIOD"], on["SQUARE_HIGH_TICKS"]) == (70, high)


@pytest.mark.parametrize("fraction", [0.005, 0.995, 1.0, -0.1])
def test_a_fraction_without_a_high_or_a_low_tick_is_refused(fraction: float) -> None:
    with pytest.raises(ParamError, match="high_fraction"):
        _plan(high_fraction=fraction)
