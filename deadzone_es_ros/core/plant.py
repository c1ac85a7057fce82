"""The plant step: the discrete WHEEL model behind the true input dead-zone D_δ (Fig 2.5)."""

from __future__ import annotations

import numpy as np

from .dead_zone import dead_zone
from .models import WheelModel


class WheelPlant:
    """``x(k+1) = A x + B D_δ(u)``, ``y = C x + D D_δ(u)``, θ = x[theta_state]; batched over rows.

    x(0) is the model's ``initial_state``.

    Optional noise (input and sensor, Gaussian, seeded) is off by default, so runs are
    deterministic.
    """

    def __init__(self, model: WheelModel, true_dead_zone, batch: int = 1,
                 process_noise_std: float = 0.0, measurement_noise_std: float = 0.0, seed: int = 0,
                 actuator_limit: float = np.inf):
        self.model = model
        self.true_dead_zone = true_dead_zone
        self.actuator_limit = actuator_limit
        self._At = model.A.T.copy()
        self._B = model.B.copy()
        self._Ct = model.C.T.copy()
        self._D = model.D.copy() if model.has_feedthrough else None
        self._theta = model.theta_state
        self._x0 = np.asarray(model.initial_state, dtype=float)
        self.process_noise_std = process_noise_std
        self.measurement_noise_std = measurement_noise_std
        self._rng = np.random.default_rng(seed)
        self.x = np.zeros((batch, model.n_states))
        self.reset()

    def reset(self) -> None:
        self.x[:] = self._x0

    @property
    def theta(self) -> np.ndarray:
        """θ(k) of the current state."""
        return self.x[:, self._theta]

    def measure(self) -> np.ndarray:
        """y(k) = C x(k) (+ sensor noise) before the input acts: for models without feedthrough."""
        y = self.x @ self._Ct
        if self.measurement_noise_std:
            y = y + self._rng.normal(0.0, self.measurement_noise_std, y.shape)
        return y

    def step(self, u):
        """Apply u(k), saturated to ±actuator_limit; return (u_applied, y(k), θ(k)) and advance x."""
        limit = self.actuator_limit
        u_applied = dead_zone(np.minimum(np.maximum(u, -limit), limit), self.true_dead_zone)
        if self.process_noise_std:
            u_applied = u_applied + self._rng.normal(0.0, self.process_noise_std, u_applied.shape)
        theta = self.x[:, self._theta].copy()
        y = self.x @ self._Ct
        if self._D is not None:
            y = y + u_applied[:, None] * self._D
        if self.measurement_noise_std:
            y = y + self._rng.normal(0.0, self.measurement_noise_std, y.shape)
        self.x = self.x @ self._At + u_applied[:, None] * self._B
        return u_applied, y, theta
