"""The gain banks' defaults equal the PFC-O design recomputed from the paper (docs/paper.md), quantised.

Independent of protocol/: built here with numpy and python-control from eq (6), eq (7) and the paper's
design parameters (position psi 0.95, n 2, observer poles 0.05/0.04/0.001; force psi 0.92, n 2,
0.05/0.23/0.01; compliance psi 0.92, n 2, 0.05/0.2/0.01).
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from protocol.registers import by_name
from protocol.values import quantize

EQ6 = ((-1.932, 1.09, -0.1577), (0.001269, 0.0004517, -0.0003498))
EQ7 = ((-0.6513, -0.2287, -0.05708), (0.04097, 0.04577, 0.01379))
DESIGNS = {
    "POSITION": (EQ6, 0.95, 2, (0.05, 0.04, 0.001)),
    "FORCE": (EQ7, 0.92, 2, (0.05, 0.23, 0.01)),
    "COMPLIANCE": (EQ7, 0.92, 2, (0.05, 0.2, 0.01)),
}


def companion(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq (35) form (docs/paper.md): A = [[-a1, -a2, -a3], [1, 0, 0], [0, 1, 0]], B = e1, C = b."""
    A = np.array([[-a[0], -a[1], -a[2]], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return A, np.array([[1.0], [0.0], [0.0]]), np.array([list(b)])


def design(
    a: tuple[float, ...], b: tuple[float, ...], psi: float, n: int, poles: tuple[float, ...]
) -> tuple[float, np.ndarray, float, np.ndarray]:
    """S, Kc, Pc and K_ob per docs/paper.md (one coincidence point n, input held over the horizon)."""
    A, B, C = companion(a, b)
    k_ob = control.place(A.T, C.T, poles).T.ravel()
    s = (C @ sum(np.linalg.matrix_power(A, i) for i in range(n)) @ B).item()
    kc = ((C @ np.linalg.matrix_power(A, n) - psi**n * C) / s).ravel()
    pc = (1 - psi**n) / s
    return s, kc, pc, k_ob


def bank(prefix: str, names: list[str]) -> list[int]:
    return [by_name(f"{prefix}_{name}").default for name in names]


@pytest.mark.parametrize("prefix", list(DESIGNS))
def test_defaults_equal_the_recomputed_design_after_quantisation(prefix: str) -> None:
    (a, b), psi, n, poles = DESIGNS[prefix]
    _, kc, pc, k_ob = design(a, b, psi, n, poles)
    reg = by_name(f"{prefix}_A1")
    assert bank(prefix, ["A1", "A2", "A3"]) == [quantize(x, reg.scale) for x in a]
    assert bank(prefix, ["C1", "C2", "C3"]) == [quantize(x, by_name(f"{prefix}_C1").scale) for x in b]
    assert bank(prefix, ["KC1", "KC2", "KC3"]) == [quantize(x, by_name(f"{prefix}_KC1").scale) for x in kc]
    assert bank(prefix, ["PC"]) == [quantize(pc, by_name(f"{prefix}_PC").scale)]
    assert bank(prefix, ["KOB1", "KOB2", "KOB3"]) == [
        quantize(x, by_name(f"{prefix}_KOB1").scale) for x in k_ob
    ]
    assert bank(prefix, ["PSI", "N"]) == [quantize(psi, by_name(f"{prefix}_PSI").scale), n]


def test_recomputation_matches_the_leads_reference_numbers() -> None:
    s, kc, pc, k_ob = design(*EQ6, 0.95, 2, (0.05, 0.04, 0.001))
    assert s == pytest.approx(0.004172408, rel=1e-6)
    assert kc == pytest.approx([0.65456249, -0.80822697, 0.1853994], rel=1e-6)
    assert pc == pytest.approx(23.3678010, rel=1e-6)
    assert k_ob == pytest.approx([1112.11882, 348.698805, -778.198869], rel=1e-6)
    _, kc, pc, k_ob = design(*EQ7, 0.92, 2, (0.05, 0.23, 0.01))
    assert kc == pytest.approx([0.3145017, -0.17483978, -0.06644283], rel=1e-6)
    assert pc == pytest.approx(1.35421360, rel=1e-6)
    assert k_ob == pytest.approx([5.62000061, 3.17579151, -1.0375201], rel=1e-6)
    _, _, _, k_ob = design(*EQ7, 0.92, 2, (0.05, 0.2, 0.01))
    assert k_ob == pytest.approx([5.76367229, 3.38621731, 0.01270341], rel=1e-6)


@pytest.mark.parametrize("prefix", list(DESIGNS))
def test_quantised_gains_keep_the_designed_poles(prefix: str) -> None:
    """Decoded from the registers, observer and PFC loop poles stay where the unquantised design puts them."""
    (a, b), psi, n, poles = DESIGNS[prefix]
    _, kc_exact, _, _ = design(a, b, psi, n, poles)

    def decoded(names: list[str]) -> np.ndarray:
        return np.array([by_name(f"{prefix}_{x}").default * by_name(f"{prefix}_{x}").scale for x in names])

    A, B, C = companion(tuple(decoded(["A1", "A2", "A3"])), tuple(decoded(["C1", "C2", "C3"])))
    k_ob = decoded(["KOB1", "KOB2", "KOB3"]).reshape(3, 1)
    observer = np.sort_complex(np.linalg.eigvals(A - k_ob @ C))
    assert observer == pytest.approx(np.sort_complex(np.array(poles, dtype=complex)), abs=1e-4)
    loop = np.sort_complex(np.linalg.eigvals(A - B @ decoded(["KC1", "KC2", "KC3"]).reshape(1, 3)))
    exact = np.sort_complex(np.linalg.eigvals(A - B @ kc_exact.reshape(1, 3)))
    assert loop == pytest.approx(exact, abs=1e-5)
    if prefix == "POSITION":  # docs/paper.md: poles 0.950, 0.400, -0.073
        assert np.sort(loop.real) == pytest.approx([-0.073, 0.400, 0.950], abs=1e-3)
