"""PFC-O runtime: the paper's law with its observer, and the offset-free independent-model variant.

The model is the ARX 3-3-1 of eq (6) or (7) in the companion form of eq (35) (docs/paper.md, Models and
state space):

    A = [[-a1, -a2, -a3], [1, 0, 0], [0, 1, 0]],  B = [1, 0, 0]^T,  C = [b1, b2, b3].

With one coincidence point n and the input held over the horizon, the prediction is
y(k+n) = C A^n x + S u with S = C (I + A + ... + A^(n-1)) B, the reference trajectory is eq (15),
w(k+n) = r - (r - y_k) psi^n, and the gains are (eq 19/30 as corrected in docs/paper.md, PFC law)

    Kc = (C A^n - psi^n C) / S,    Pc = (1 - psi^n) / S.

Two laws, selected by the CONTROL_LAW register (:class:`protocol.constants.ControlLaw`):

* ``PAPER`` (eq 19/29 and the observer of eq 20): u(k) = Pc r - Kc x_hat(k), then
  x_hat(k+1) = A x_hat(k) + B u(k) + K_ob (y(k) - C x_hat(k)). It is the general law with y_k
  replaced by C x_hat, offset-free only for a perfect model.
* ``OFFSET_FREE`` (independent model, the default): x_m(k+1) = A x_m(k) + B u(k) runs open loop,
  d(k) = y(k) - C x_m(k) is added to the prediction, and u(k) = (w(k+n) - C A^n x_m(k) - d(k)) / S,
  which is u(k) = Pc (r - y) - (Kc - Pc C) x_m(k). In steady state (u, x_m constant)
  -(Kc - Pc C) x_m = u, so the law forces y = r whatever the plant-model mismatch.

Input of the observer/model: the controller output *after* the PWM limit (the saturated command, before the
valve dead-zone mapping of :mod:`emulator.firmware.actuation`), so neither law winds up when the valves
saturate. The caller passes it to :meth:`PfcController.update` after clamping.

Everything is plain float arithmetic on the three states (no numpy, no allocation per tick): the gains are
decoded to floats once, when the register bank is written (:meth:`PfcController.configure`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from protocol.constants import ControlLaw

PFC_DEGENERATE_GAIN: Final = 1e-12
"""|A(1)| or |B(1)| below this is treated as zero when the PFC state is reset at rest (a pure integrator has
no rest state under a nonzero input; a model with B(1) = 0 has no rest state showing a nonzero output)."""


@dataclass(frozen=True, slots=True)
class PfcGains:
    """One decoded gain bank, in engineering units (the output's unit per PWM count for the model).

    ``a`` are the A(z^-1) coefficients a1..a3 (A(z^-1) = 1 + a1 z^-1 + a2 z^-2 + a3 z^-3), ``b`` the
    B(z^-1) coefficients b1..b3 (the row C), ``kc`` the row Kc, ``pc`` the scalar Pc, ``kob`` the observer
    column K_ob (eq 33: a 3x1 column, docs/paper.md, Observer). ``psi`` and ``n`` are the design parameters
    the gains were computed from; the runtime does not use them (they are informational, as on the board).
    """

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    kc: tuple[float, float, float]
    pc: float
    kob: tuple[float, float, float]
    psi: float
    n: int


def model_steady_state(a: tuple[float, float, float], u: float) -> float:
    """Each state of the companion model at rest under a constant input u: x_i = u / A(1).

    From x = A x + B u with the eq (35) form: x1 = -a1 x1 - a2 x2 - a3 x3 + u and x1 = x2 = x3, so
    x_i = u / (1 + a1 + a2 + a3). Returns 0 when A(1) is (nearly) zero: a pure integrator has no rest
    state under a nonzero input.
    """
    a_at_1 = 1.0 + a[0] + a[1] + a[2]
    if abs(a_at_1) < PFC_DEGENERATE_GAIN:
        return 0.0
    return u / a_at_1


def state_for_output(b: tuple[float, float, float], y: float) -> float:
    """Each state of the companion model at rest with output y: x_i = y / B(1), B(1) = b1 + b2 + b3.

    Returns 0 when B(1) is (nearly) zero (no rest state of the model shows that output).
    """
    b_at_1 = b[0] + b[1] + b[2]
    if abs(b_at_1) < PFC_DEGENERATE_GAIN:
        return 0.0
    return y / b_at_1


class PfcController:
    """PFC-O on one gain bank: call :meth:`output`, clamp, then :meth:`update` with the clamped value.

    Bumpless reset (:meth:`reset`), called on every mode change:

    * ``OFFSET_FREE``: the internal model is put at its rest state for the previous command u_prev
      (x_m,i = u_prev / A(1), see :func:`model_steady_state`); d = y - C x_m then makes the prediction
      equal the measured output, and the first output is u_prev + Pc (r - y): with the setpoint at the
      measured output the command does not jump.
    * ``PAPER``: the observer has no disturbance state, so it is put at the model's rest state whose
      output is the measured y (x_hat,i = y / B(1), :func:`state_for_output`): C x_hat = y and the
      innovation starts at zero; the first output is that rest state's input plus Pc (r - y).
    """

    __slots__ = (
        "_f1",
        "_f2",
        "_f3",
        "_g1",
        "_g2",
        "_g3",
        "_offset_free",
        "a",
        "b",
        "b1",
        "b2",
        "b3",
        "k1",
        "k2",
        "k3",
        "kc1",
        "kc2",
        "kc3",
        "law",
        "pc",
        "x1",
        "x2",
        "x3",
    )

    def __init__(self, gains: PfcGains, law: ControlLaw = ControlLaw.OFFSET_FREE) -> None:
        self.x1 = self.x2 = self.x3 = 0.0
        self.configure(gains, law)

    def configure(self, gains: PfcGains, law: ControlLaw) -> None:
        """Load a decoded gain bank and the law (the state is kept; call :meth:`reset` to re-initialise)."""
        self.law = ControlLaw(law)
        self._offset_free = self.law is ControlLaw.OFFSET_FREE
        self.a = gains.a
        self.b = gains.b
        self._f1, self._f2, self._f3 = -gains.a[0], -gains.a[1], -gains.a[2]
        self.b1, self.b2, self.b3 = gains.b
        self.kc1, self.kc2, self.kc3 = gains.kc
        self.pc = gains.pc
        self.k1, self.k2, self.k3 = gains.kob
        # offset-free law: u = Pc (r - y) - g . x_m with g = Kc - Pc C
        self._g1 = self.kc1 - self.pc * self.b1
        self._g2 = self.kc2 - self.pc * self.b2
        self._g3 = self.kc3 - self.pc * self.b3

    def clear(self) -> None:
        """The power-up state: x = 0."""
        self.x1 = self.x2 = self.x3 = 0.0

    def reset(self, y: float, u_prev: float) -> None:
        """Bumpless re-initialisation at measured output ``y`` after command ``u_prev`` (see class doc)."""
        x = model_steady_state(self.a, u_prev) if self._offset_free else state_for_output(self.b, y)
        self.x1 = self.x2 = self.x3 = x

    def output(self, r: float, y: float) -> float:
        """The unclamped command u(k) for setpoint r and measured output y (same unit as the model output)."""
        if self._offset_free:
            return self.pc * (r - y) - (self._g1 * self.x1 + self._g2 * self.x2 + self._g3 * self.x3)
        return self.pc * r - (self.kc1 * self.x1 + self.kc2 * self.x2 + self.kc3 * self.x3)

    def update(self, u_applied: float, y: float) -> None:
        """Advance the state one sample with the command actually applied (after the PWM limit).

        ``OFFSET_FREE``: x_m(k+1) = A x_m(k) + B u(k). ``PAPER``: eq (20),
        x_hat(k+1) = A x_hat(k) + B u(k) + K_ob (y(k) - C x_hat(k)), each row with its own gain k_i
        (eq 38-39 corrected: docs/paper.md, Observer).
        """
        x1, x2, x3 = self.x1, self.x2, self.x3
        nx1 = self._f1 * x1 + self._f2 * x2 + self._f3 * x3 + u_applied
        if self._offset_free:
            self.x1, self.x2, self.x3 = nx1, x1, x2
            return
        innovation = y - (self.b1 * x1 + self.b2 * x2 + self.b3 * x3)
        self.x1 = nx1 + self.k1 * innovation
        self.x2 = x1 + self.k2 * innovation
        self.x3 = x2 + self.k3 * innovation

    def predicted_output(self) -> float:
        """C x: the observer's estimate (PAPER) or the internal model's output (OFFSET_FREE)."""
        return self.b1 * self.x1 + self.b2 * self.x2 + self.b3 * self.x3
