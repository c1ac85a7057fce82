"""The plant step: the discrete WHEEL model behind the true input dead-zone D_δ (Fig 2.5).

Products with the model's matrices are summed in a fixed order (:func:`ordered_product`), the
order of the compiled kernels (:mod:`.kernels`), so the nodes and the offline simulator agree
bit for bit whichever of the two the simulator runs.
"""

from __future__ import annotations

import numpy as np

from .dead_zone import dead_zone
from .models import WheelModel


#: Up to this many rows the ordered products use one ``np.add.accumulate`` (fewest numpy calls);
#: above, a loop over the m terms (contiguous rows). Both add the same terms in the same order.
_FEW_ROWS = 8


def ordered_product(x: np.ndarray, Mt: np.ndarray) -> np.ndarray:
    """x @ Mt for x of shape (batch, m), Mt of shape (m, q), summed left to right:
    out[b, i] = ((x[b, 0] Mt[0, i] + x[b, 1] Mt[1, i]) + …) + x[b, m−1] Mt[m−1, i].

    A BLAS matmul leaves the summation order (and the use of FMA) to the library; here every
    product is an elementwise (correctly rounded) numpy multiply and the sums are added strictly
    in sequence (``np.add.accumulate`` is sequential by definition), exactly as
    :func:`.kernels._row_product` does.
    """
    if x.shape[0] <= _FEW_ROWS:
        return np.add.accumulate(x[:, :, None] * Mt, axis=1)[:, -1]
    out = x[:, 0, None] * Mt[0]
    for j in range(1, Mt.shape[0]):
        out += x[:, j, None] * Mt[j]
    return out


def ordered_dot(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """x @ v for x of shape (batch, m), v of shape (m,), summed left to right (:func:`.kernels._dot`)."""
    if x.shape[0] <= _FEW_ROWS:
        return np.add.accumulate(x * v, axis=1)[:, -1]
    out = x[:, 0] * v[0]
    for j in range(1, v.shape[0]):
        out += x[:, j] * v[j]
    return out


class WheelPlant:
    """``x(k+1) = A x + B D_δ(u)``, ``y = C x + D D_δ(u)``, θ = x[theta_state]; batched over rows.

    x(0) is the model's ``initial_state``.

    Optional noise (input and sensor, Gaussian, seeded) is off by default, so runs are
    deterministic. An optional ``dead_zone_schedule`` (:mod:`.dead_zone_schedule`) makes the
    true width drift: step k applies δ(k) = max(true_dead_zone + Δδ(k·Ts), 0); without one the
    width is ``true_dead_zone`` itself (no offset is added).
    """

    def __init__(self, model: WheelModel, true_dead_zone, batch: int = 1,
                 process_noise_std: float = 0.0, measurement_noise_std: float = 0.0, seed: int = 0,
                 actuator_limit: float = np.inf, dead_zone_schedule=None, sample_time: float = 0.01):
        self.model = model
        self.true_dead_zone = true_dead_zone
        self.dead_zone_schedule = dead_zone_schedule
        self.sample_time = sample_time
        self.k = 0                 # index of the next step (the schedule's clock)
        self.actuator_limit = actuator_limit
        self._At = model.A.T.copy()
        self._B = model.B.copy()
        self._Ct = model.C.T.copy()
        self._D = model.D.copy() if model.has_feedthrough else None
        # [Cᵀ | Aᵀ]: y and A x from one ordered product (its columns are independent sums).
        self._CtAt = np.concatenate([self._Ct, self._At], axis=1)
        self._p = self._Ct.shape[1]
        self._theta = model.theta_state
        self._x0 = np.asarray(model.initial_state, dtype=float)
        self.process_noise_std = process_noise_std
        self.measurement_noise_std = measurement_noise_std
        self._rng = np.random.default_rng(seed)
        self.x = np.zeros((batch, model.n_states))
        self.reset()

    def reset(self) -> None:
        self.x[:] = self._x0
        self.k = 0

    @property
    def dead_zone_now(self):
        """The true width δ the next step applies (``true_dead_zone`` without a schedule)."""
        if self.dead_zone_schedule is None:
            return self.true_dead_zone
        return self.dead_zone_schedule.width(self.true_dead_zone, self.k, self.sample_time)

    @property
    def theta(self) -> np.ndarray:
        """θ(k) of the current state."""
        return self.x[:, self._theta]

    def measure(self) -> np.ndarray:
        """y(k) = C x(k) (+ sensor noise) before the input acts: for models without feedthrough."""
        y = ordered_product(self.x, self._Ct)
        if self.measurement_noise_std:
            y = y + self._rng.normal(0.0, self.measurement_noise_std, y.shape)
        return y

    def step(self, u):
        """Apply u(k), saturated to ±actuator_limit; return (u_applied, y(k), θ(k)) and advance x."""
        limit = self.actuator_limit
        u_applied = dead_zone(np.minimum(np.maximum(u, -limit), limit), self.dead_zone_now)
        self.k += 1
        if self.process_noise_std:
            u_applied = u_applied + self._rng.normal(0.0, self.process_noise_std, u_applied.shape)
        theta = self.x[:, self._theta].copy()
        products = ordered_product(self.x, self._CtAt)          # [C x | A x]
        y = products[:, :self._p]
        if self._D is not None:
            y = y + u_applied[:, None] * self._D
        if self.measurement_noise_std:
            y = y + self._rng.normal(0.0, self.measurement_noise_std, y.shape)
        self.x = products[:, self._p:] + u_applied[:, None] * self._B
        return u_applied, y, theta
