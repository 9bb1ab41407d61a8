"""Design -> gain-bank register values, checked against the protocol table's own defaults."""

from __future__ import annotations

import numpy as np
import pytest
from paper_design_data import (
    COMPLIANCE_POLES,
    FORCE_POLES,
    FORCE_PSI,
    POSITION_POLES,
    POSITION_PSI,
    TS_S,
)

from bench.design.design import design_pfc_o
from bench.design.registers import (
    bank_from_registers,
    bank_raw_values,
    board_states,
    decode_bank,
    decode_raw,
    design_bank,
    design_raw_values,
)
from bench.design.stability import assess_stability
from bench.design.statespace import companion_form
from protocol.constants import ControlLaw, DeviceKind
from protocol.registers import by_name, defaults


def paper_design(model, psi, poles, step=10.0):
    return design_pfc_o(
        model,
        ts_s=TS_S,
        psi=psi,
        n=2,
        observer_poles=poles,
        law=ControlLaw.OFFSET_FREE,
        reference_step=step,
        pwm_limit=255,
        max_first_move_factor=4,
    )


@pytest.mark.parametrize(
    ("bank", "which", "psi", "poles"),
    [
        ("position", "position", POSITION_PSI, POSITION_POLES),
        ("force", "force", FORCE_PSI, FORCE_POLES),
        ("compliance", "force", FORCE_PSI, COMPLIANCE_POLES),
    ],
)
def test_paper_designs_give_the_register_tables_defaults(request, bank, which, psi, poles) -> None:
    model = request.getfixturevalue(f"{which}_model")
    raw = bank_raw_values(paper_design(model, psi, poles), bank)
    table = defaults(DeviceKind.ACTUATOR)
    assert len(raw) == 15
    for name, value in raw.items():
        assert value == table[by_name(name).address], name


def test_lower_order_model_is_zero_padded_without_changing_the_loop() -> None:
    model = companion_form([-1.2, 0.35], [0.02, 0.01])  # a 2-2-1 model
    design = paper_design(model, 0.9, (0.1, 0.2))
    values = decode_raw(bank_raw_values(design, "force"))
    assert values["FORCE_A3"] == 0 and values["FORCE_C3"] == 0 and values["FORCE_KC3"] == 0
    padded = companion_form(
        [values[f"FORCE_A{i}"] for i in (1, 2, 3)], [values[f"FORCE_C{i}"] for i in (1, 2, 3)]
    )
    kc = np.array([[values[f"FORCE_KC{i}"] for i in (1, 2, 3)]])
    loop = np.linalg.eigvals(padded.a - padded.b @ kc)
    expected = [*assess_stability(model, design.gains, design.k_ob_array(), design.law).pfc, 0.0]
    np.testing.assert_allclose(np.sort_complex(loop), np.sort_complex(np.asarray(expected)), atol=1e-5)


def test_too_many_states_are_refused() -> None:
    model = companion_form([-0.5, 0.1, 0.01, 0.001], [0.1, 0.05, 0.01, 0.01])
    design = paper_design(model, 0.9, (0.1, 0.2, 0.3, 0.05))
    assert board_states("position") == 3
    with pytest.raises(ValueError, match="4 states but the board's POSITION bank holds 3"):
        bank_raw_values(design, "position")


def test_out_of_range_gain_names_the_register() -> None:
    model = companion_form(
        [-0.5, 0.1, 0.01], [1e-6, 0.5e-6, 0.1e-6]
    )  # tiny input gain: Pc ~ 1e5 PWM per unit
    design = design_pfc_o(
        model,
        ts_s=TS_S,
        psi=0.5,
        n=1,
        observer_poles=(0.1, 0.2, 0.3),
        law=ControlLaw.PAPER,
        reference_step=1e-6,
        pwm_limit=255,
        max_first_move_factor=4,
    )
    with pytest.raises(ValueError, match=r"POSITION_(KC|PC|KOB)") as excinfo:
        bank_raw_values(design, "position")
    assert "outside" in str(excinfo.value)


def test_unknown_bank_and_law_register_values() -> None:
    with pytest.raises(ValueError, match="unknown gain bank 'torque'"):
        board_states("torque")
    assert by_name("CONTROL_LAW").default == int(ControlLaw.OFFSET_FREE)


def test_a_design_round_trips_through_the_registers(position_model) -> None:
    """Encode, quantise, decode: the bank the board holds is the design's to the registers' resolution,
    and decoding raw values or engineering values gives the same bank."""
    design = paper_design(position_model, POSITION_PSI, POSITION_POLES)
    raw = design_raw_values(design, "position")
    assert raw["CONTROL_LAW"] == int(ControlLaw.OFFSET_FREE)
    decoded = decode_bank(raw, "position")
    assert decoded == bank_from_registers(decode_raw(raw), "position")
    exact = design_bank(design, "position")
    np.testing.assert_allclose(decoded.a, exact.a, atol=1e-7)
    np.testing.assert_allclose(decoded.kc, exact.kc, atol=1e-6)
    np.testing.assert_allclose(decoded.kob, exact.kob, atol=1e-4)
    assert (decoded.gains.n, decoded.gains.psi) == (2, pytest.approx(POSITION_PSI))
    assert decoded.gains.s == pytest.approx(design.gains.s, rel=1e-6)
    a_mat, b_vec, c_vec = decoded.matrices()
    np.testing.assert_allclose(a_mat, position_model.a, atol=1e-7)
    np.testing.assert_array_equal(b_vec, position_model.b[:, 0])
    np.testing.assert_allclose(c_vec, position_model.c[0], atol=1e-9)


def test_a_snapshot_without_the_bank_names_the_register() -> None:
    with pytest.raises(ValueError, match="lacks FORCE_A1 of the force gain bank"):
        bank_from_registers({}, "force")
