"""Discrete LQG design (§4.3, Appendix D) and the controller step function.

Design follows MATLAB's ``dlqr`` and ``kalman(ss(A,[B B],C,[D D]),W,V)``: process noise w
enters through B (and through D when the model has feedthrough), so the Kalman Riccati
equation has Qn = B W Bᵀ, Rn = V + D W Dᵀ and cross term Nn = B W Dᵀ.

Estimator forms:

* ``predictive`` — x̂(k|k−1); u(k) is computed before y(k) is available:
  x̂(k+1|k) = A x̂ + B u_f + L (y − C x̂ − D u_f),  L = (A P Cᵀ + Nn)(C P Cᵀ + Rn)⁻¹.
* ``current`` — x̂(k|k) = x̂(k|k−1) + M (y − C x̂(k|k−1)), M = P Cᵀ (C P Cᵀ + Rn)⁻¹, then
  u(k) from x̂(k|k). Needs D = 0 (otherwise y(k) depends on u(k): an algebraic loop).

Which input u_f the filter is fed (``kalman_input``):

* ``applied`` — the input the plant actually received, D_δ(u). The filter then models
  the plant exactly, and the estimate stays consistent while the dead-zone is mis-compensated.
* ``command`` — the controller's own output u = D̂_δ̂(v). What a robot without a current
  sensor has, but the filter then takes u for the plant's input although the plant received
  D_δ(u) = v + (δ̂ − δ) sign(v) for |u| > δ: it is fed δ̂ sign(v) too much at every step, even at
  δ̂ = δ, and the static map J(δ̂) no longer has its minimum at δ (docs/kalman_input.md).
* ``compensator_model`` — the command passed through the compensator's own model of the
  dead-zone, D_δ̂(u) with the δ̂ (δ(k) of eq 3.4, dither included) the command was computed with:
  D_δ̂(D̂_δ̂(v)) = v (eq 2.4), the LQG's own input. Needs no sensor; at δ̂ = δ it equals the
  applied input, so the map's minimum stays at δ (docs/kalman_input.md).

Products with the gains are summed left to right (:func:`.plant.ordered_product`), the order of
the compiled kernels (:mod:`.kernels`), so both give the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dead_zone import dead_zone, dead_zone_inverse
from .models import WheelModel
from .plant import ordered_dot, ordered_product


@dataclass(frozen=True)
class LqgDesign:
    """Gains of the discrete LQG regulator for one model."""

    A: np.ndarray
    B: np.ndarray            # (n,)
    C: np.ndarray            # (p, n)
    D: np.ndarray            # (p,)
    K: np.ndarray            # (n,) state feedback, v = −K x̂ (eq 4.13)
    L: np.ndarray            # (n, p) predictive Kalman gain
    M: np.ndarray            # (n, p) current (innovation) gain
    closed_loop_poles: np.ndarray
    estimator_poles: np.ndarray


def solve_dare(A, B, Q, R, S):
    """The stabilising solution X of the discrete algebraic Riccati equation
    AᵀXA − X − (AᵀXB + S)(BᵀXB + R)⁻¹(BᵀXA + Sᵀ) + Q = 0 and its gain G = (BᵀXB + R)⁻¹(BᵀXA + Sᵀ).

    scipy's solver, followed by the very operations of python-control's ``dare`` (scipy
    method, the one it uses without slycot), so the gains are python-control's bit for bit
    (``tests/test_lqg.py``) while no node pays the ~1 s import of python-control at start-up
    (a restarted controller rejoins sooner)."""
    from scipy.linalg import solve, solve_discrete_are

    # fresh C-ordered copies, as python-control makes: the products below round by memory layout
    A, B, Q, R, S = (np.array(M, ndmin=2, dtype=float) for M in (A, B, Q, R, S))
    X = solve_discrete_are(A, B, Q, R, e=None, s=S)
    G = solve(B.T @ X @ B + R, B.T @ X @ A + S.T)
    return X, G


def design_lqg(model: WheelModel, state_weight: float, input_weight: float,
               process_noise_cov: float, measurement_noise_cov: float) -> LqgDesign:
    """LQR (Q = q I, R; MATLAB's and python-control's ``dlqr``) and the Kalman gains from the
    dual Riccati equation (``kalman``), both with :func:`solve_dare`."""
    A, B, C, D = model.A, model.B.reshape(-1, 1), model.C, model.D.reshape(-1, 1)
    n, p = A.shape[0], C.shape[0]
    # dlqr: no cross weight (python-control passes zeros, and so does this, for the same bits)
    _, K = solve_dare(A, B, state_weight * np.eye(n), np.array([[input_weight]]), np.zeros((n, 1)))
    W = np.array([[process_noise_cov]])
    Qn = B @ W @ B.T
    Rn = measurement_noise_cov * np.eye(p) + D @ W @ D.T
    Nn = B @ W @ D.T
    # Filter DARE is the dual of the regulator one: dare(Aᵀ, Cᵀ, Qn, Rn, S = Nn).
    P, _ = solve_dare(A.T, C.T, Qn, Rn, Nn)
    innovation = C @ P @ C.T + Rn
    L = (A @ P @ C.T + Nn) @ np.linalg.inv(innovation)
    M = P @ C.T @ np.linalg.inv(innovation)
    K = np.asarray(K, dtype=float).reshape(-1)
    return LqgDesign(A=A, B=B.reshape(-1), C=C, D=D.reshape(-1), K=K, L=L, M=M,
                     closed_loop_poles=np.linalg.eigvals(A - B @ K.reshape(1, -1)),
                     estimator_poles=np.linalg.eigvals(A - L @ C))


#: ``controller.kalman_input`` choices, in the order of the compiled kernels' code (.kernels).
KALMAN_INPUTS = ("applied", "command", "compensator_model")


class LqgController:
    """LQG regulator followed by the dead-zone inverse D̂_δ (Fig 2.6), batched over rows.

    Per step: ``u = command(delta[, y])`` then, once the plant has acted,
    ``update(y, u, u_applied)``. State is kept as an array of shape (batch, n).
    """

    def __init__(self, design: LqgDesign, estimator_form: str = "predictive",
                 kalman_input: str = "applied", batch: int = 1, excitation=None):
        if estimator_form not in ("predictive", "current"):
            raise ValueError(f"estimator_form must be 'predictive' or 'current', not {estimator_form!r}")
        if kalman_input not in KALMAN_INPUTS:
            raise ValueError(f"kalman_input must be one of {', '.join(KALMAN_INPUTS)}, not {kalman_input!r}")
        if estimator_form == "current" and np.any(design.D != 0.0):
            raise ValueError("the current estimator form needs a model without feedthrough (D = 0)")
        self.design = design
        self.estimator_form = estimator_form
        self.kalman_input = kalman_input
        self._At = design.A.T.copy()
        self._Ct = design.C.T.copy()
        self._CtAt = np.concatenate([self._Ct, self._At], axis=1)   # C x̂ and A x̂ in one ordered product
        self._p = self._Ct.shape[1]
        self._Lt = design.L.T.copy()
        self._Mt = design.M.T.copy()
        self._K = design.K.copy()
        self._B = design.B.copy()
        self._D = design.D.copy() if np.any(design.D != 0.0) else None
        self.x_hat = np.zeros((batch, design.A.shape[0]))
        # Identification excitation r¹ (core.excitation, Appendix B): added to v before D̂_δ.
        # None (excitation.kind: none) leaves command() exactly as it was, float op for float op.
        self.excitation = excitation
        self.last_excitation = 0.0       # r¹ of the last command (0 without excitation)
        self._k = 0                      # commands issued: the step index of the next r¹(k)
        self.last_delta = 0.0            # δ of the last command: compensator_model's D_δ(u)

    def reset(self) -> None:
        self.x_hat[:] = 0.0
        self.last_excitation = 0.0
        self._k = 0
        self.last_delta = 0.0

    def command(self, delta, y=None) -> np.ndarray:
        """u(k) = D̂_δ(−K x̂ + r¹(k)) (eq 2.2, 4.13); ``y`` = y(k) is needed by the current form only.

        r¹(k) is the identification excitation (:mod:`.excitation`), added before the dead-zone
        inverse so that a matched compensator passes it to the plant unchanged (Fig B.1)."""
        if self.estimator_form == "current":
            innovation = y - ordered_product(self.x_hat, self._Ct)
            self.x_hat = self.x_hat + ordered_product(innovation, self._Mt)
        v = -ordered_dot(self.x_hat, self._K)
        if self.excitation is not None:
            self.last_excitation = self.excitation.value(self._k)
            self._k += 1
            v = v + self.last_excitation
        self.last_delta = delta
        return dead_zone_inverse(v, delta)

    def update(self, y, u_command, u_applied) -> None:
        """Advance the estimate to x̂(k+1|k) with y(k) and the fed input (``kalman_input``):
        u_a, u, or D_δ(u) (eq 2.1) with the δ of the last :meth:`command`."""
        if self.kalman_input == "applied":
            u_f = u_applied
        elif self.kalman_input == "command":
            u_f = u_command
        else:
            u_f = dead_zone(u_command, self.last_delta)
        drive = u_f[:, None] * self._B
        if self.estimator_form == "predictive":
            products = ordered_product(self.x_hat, self._CtAt)           # [C x̂ | A x̂]
            innovation = y - products[:, :self._p]
            if self._D is not None:
                innovation = innovation - u_f[:, None] * self._D
            self.x_hat = products[:, self._p:] + drive + ordered_product(innovation, self._Lt)
        else:
            self.x_hat = ordered_product(self.x_hat, self._At) + drive
