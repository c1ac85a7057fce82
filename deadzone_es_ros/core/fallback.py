"""The safety layer's stand-in controller: what holds the robot while the controller is gone.

An inverted pendulum cannot wait for a controller process to restart (1.6–2.4 s measured for a
Python node); turning the motor off (u = 0) lets it fall within about a second. The plant loop
therefore runs a second, independent LQG of its own — the regulator and Kalman filter of §4.3
designed on ``controller.design_model``, *without* dead-zone compensation (D̂ with δ = 0, the
Fig 4.4a loop: a limit cycle of 0.094 rad on the physical model, far inside any tilt limit) —
whose filter follows every tick, fed y(k) and the input the plant actually sent. It is never in
charge while valid commands arrive; from the first tick the watchdog finds the controller
silent it is, so the hand-over is bumpless: its estimate x̂(k|k−1) is already converged.

Predictive form, as the graph's controller (eq 4.13 and the predictive filter of :mod:`.lqg`):
``u_fb(k) = −K x̂(k|k−1)``; ``x̂(k+1|k) = A x̂ + B u(k) + L (y(k) − C x̂ − D u(k))``, with u(k) the
input applied in step k, whoever computed it.
"""

from __future__ import annotations

import numpy as np

from .lqg import LqgController, LqgDesign


class FallbackStabiliser:
    """LQG without compensation, following the loop every tick (see the module docstring)."""

    def __init__(self, design: LqgDesign):
        # kalman_input "applied": update() is fed what the plant sent (the loop passes the
        # actuator's applied input where the driver knows it, else the command it sent)
        self._lqg = LqgController(design, "predictive", "applied", batch=1)
        self._At = design.A.T.copy()
        self._B = design.B.copy()
        self._zero = np.zeros(1)
        self._y = np.zeros((1, design.C.shape[0]))
        self._u = np.zeros(1)
        self.ticks_in_charge = 0
        self.takeovers = 0

    def command(self) -> float:
        """u_fb(k) = −K x̂(k|k−1) (δ = 0: no compensation)."""
        return float(self._lqg.command(self._zero)[0])

    def observe(self, y, u_sent: float) -> None:
        """Advance x̂ to x̂(k+1|k) with y(k) and the input u(k) sent in step k."""
        self._y[0, :] = y
        self._u[0] = u_sent
        self._lqg.update(self._y, self._u, self._u)

    def predict(self, u_sent: float) -> None:
        """No y(k) this step (the driver's link failed): x̂(k+1|k) = A x̂(k|k−1) + B u(k), the
        prediction alone (no innovation), with the input u(k) the loop sent."""
        self._lqg.x_hat = self._lqg.x_hat @ self._At + u_sent * self._B

    def reset(self) -> None:
        self._lqg.reset()

    @property
    def x_hat(self) -> np.ndarray:
        return self._lqg.x_hat[0].copy()


__all__ = ["FallbackStabiliser"]
