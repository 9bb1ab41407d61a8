"""Independent reference for the firmware tests: the linear PFC-O closed loop, numpy + python-control.

Nothing here imports the firmware's numerics: the companion form is built from docs/paper.md (Models and
state space, eq 35), the laws from docs/paper.md (PFC law, and its offset-free variant), and the gains are
decoded from the board's registers with the protocol's own conversion (``protocol.values.to_engineering``).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from protocol.constants import ControlLaw, DeviceKind
from protocol.register_map import GAIN_BANKS
from protocol.registers import find
from protocol.values import to_engineering

TS_S = 0.01


@dataclass(frozen=True)
class Bank:
    """A gain bank decoded from raw register values, as arrays."""

    a: np.ndarray
    b: np.ndarray
    kc: np.ndarray
    pc: float
    kob: np.ndarray

    @property
    def A(self) -> np.ndarray:
        return np.array([[-self.a[0], -self.a[1], -self.a[2]], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

    @property
    def B(self) -> np.ndarray:
        return np.array([[1.0], [0.0], [0.0]])

    @property
    def C(self) -> np.ndarray:
        return self.b.reshape(1, 3)


def decode_bank(raw_of, prefix: str) -> Bank:
    """Decode bank ``prefix`` from ``raw_of(register address) -> raw`` with the protocol's conversion."""
    base = GAIN_BANKS[prefix]

    def value(offset: int) -> float:
        reg = find(DeviceKind.ACTUATOR, base + offset)
        assert reg is not None
        return to_engineering(reg, raw_of(base + offset))

    return Bank(
        a=np.array([value(i) for i in range(3)]),
        b=np.array([value(3 + i) for i in range(3)]),
        kc=np.array([value(6 + i) for i in range(3)]),
        pc=value(9),
        kob=np.array([value(10 + i) for i in range(3)]),
    )


def closed_loop(bank: Bank, law: ControlLaw) -> control.StateSpace:
    """The plant (eq 6/7 in companion form, on the deviation from its initial output) and the controller as
    one discrete state-space system. State [x_plant (3), x_controller (3)]; inputs [r, y_offset];
    outputs [y, u], y = C x_plant + y_offset the measured output, u the command."""
    A, B, C = bank.A, bank.B, bank.C
    kc = bank.kc.reshape(1, 3)
    k = bank.kob.reshape(3, 1)
    pc = bank.pc
    z = np.zeros((1, 3))
    if law is ControlLaw.PAPER:
        # u = Pc r - Kc x_hat ; x_hat+ = A x_hat + B u + K (y - C x_hat)
        a_cl = np.block([[A, -B @ kc], [k @ C, A - B @ kc - k @ C]])
        b_cl = np.block([[B * pc, np.zeros((3, 1))], [B * pc, k]])
        c_cl = np.block([[C, z], [z, -kc]])
        d_cl = np.array([[0.0, 1.0], [pc, 0.0]])
    else:
        # u = Pc (r - y) - (Kc - Pc C) x_m ; x_m+ = A x_m + B u
        g = kc - pc * C
        a_cl = np.block([[A - pc * B @ C, -B @ g], [-pc * B @ C, A - B @ g]])
        b_cl = np.block([[B * pc, -B * pc], [B * pc, -B * pc]])
        c_cl = np.block([[C, z], [-pc * C, -g]])
        d_cl = np.array([[0.0, 1.0], [pc, -pc]])
    return control.ss(a_cl, b_cl, c_cl, d_cl, TS_S)


def initial_state(bank: Bank, law: ControlLaw, y0: float) -> np.ndarray:
    """Plant at rest; controller as the firmware's documented bumpless reset from rest (u_prev = 0):
    PAPER: the model's rest state with output y0, x_i = y0 / (b1 + b2 + b3); OFFSET_FREE: the model at rest
    for u = 0, x_m = 0."""
    x_c = np.full(3, y0 / bank.b.sum()) if law is ControlLaw.PAPER else np.zeros(3)
    return np.concatenate([np.zeros(3), x_c])


def simulate(bank: Bank, law: ControlLaw, r: float, y0: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, u) over n samples for a constant setpoint r from the bumpless start at output y0."""
    sys = closed_loop(bank, law)
    t = np.arange(n) * TS_S
    u_in = np.vstack([np.full(n, r), np.full(n, y0)])
    resp = control.forced_response(sys, T=t, U=u_in, X0=initial_state(bank, law, y0))
    return resp.outputs[0], resp.outputs[1]
