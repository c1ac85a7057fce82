"""Discrete-time extremum seeker with a MOPP filter (thesis §3.1, eqs 3.3–3.15).

Per sample k, given θ(k):

* cost ``J(k) = sqrt(Σ θ(i)² / N)`` over the last N samples (eq 3.3; the printed sum
  i = k−N…k has N+1 terms, we use the N samples k−N+1…k so J is a true RMS);
* demodulation ``d2(k) = a cos(2π(k − φ)/L)`` (eq 3.9);
* MOPP filter ``ξ(k) = Σ d2(j) J(j) / L`` over the last L samples (eq 3.11), a FIR moving average;
* integrator ``δ̂(k+1) = δ̂(k) − K ξ(k)`` (eq 3.15), clamped to [δ̂_min, δ̂_max]: the *state*
  is clamped (anti-windup), not only the output;
* applied parameter ``δ(k+1) = δ̂(k+1) + d1(k+1)``, ``d1(k) = a cos(2πk/L)`` (eqs 3.4, 3.5).

Dither and integrator run from ``start_step`` on (and while enabled); before that δ = δ̂.
The dither phase follows the global sample index k, as a Simulink source block does.

MOPP window policy (``mopp_fill``), which moves the final δ̂ by a few hundredths:

* ``continuous`` — d2·J enters the window from k = 0, ES on or off, so ξ is a full-period
  average from the first active step (a free-running FIR block, as in the thesis's Simulink).
* ``restart`` — the window is emptied at ES start (and on reset/enable); the sum of the
  samples so far is still divided by L, so ξ ramps up during the first period.

All work per step is O(1): ring buffers with running sums, re-summed exactly once per
wrap so rounding cannot accumulate. Every array has a leading batch dimension.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ExtremumSeekerConfig


class MovingSum:
    """Running sum of the last ``window`` values per batch row, O(1) per push.

    The sum is recomputed from the buffer each time the ring wraps, which bounds rounding
    drift to one window's worth of additions.
    """

    def __init__(self, window: int, batch: int):
        self.window = window
        self.buffer = np.zeros((batch, window))
        self.total = np.zeros(batch)
        self.index = 0

    def clear(self, rows=slice(None)) -> None:
        self.buffer[rows] = 0.0
        self.total[rows] = 0.0

    def push(self, value: np.ndarray) -> np.ndarray:
        i = self.index
        self.total = self.total + (value - self.buffer[:, i])
        self.buffer[:, i] = value
        i += 1
        if i == self.window:
            i = 0
            self.total = self.buffer.sum(axis=1)
        self.index = i
        return self.total


@dataclass
class SeekerOutput:
    """What one step of the seeker produces (arrays of shape (batch,))."""

    delta: np.ndarray        # δ(k+1) for the compensator
    delta_hat: np.ndarray    # δ̂(k+1)
    cost: np.ndarray         # J(k)
    gradient: np.ndarray     # ξ(k)


def rms_cost(theta_squared_sum: np.ndarray, window: int) -> np.ndarray:
    """J = sqrt(Σθ²/N) (eq 3.3), guarded against a tiny negative sum from rounding."""
    return np.sqrt(np.maximum(theta_squared_sum, 0.0) / window)


class ExtremumSeeker:
    """The seeker of Fig 3.1 / D.2, batched: gain, amplitude and δ̂(0) may differ per row."""

    def __init__(self, config: ExtremumSeekerConfig, batch: int = 1, gain=None, amplitude=None,
                 delta_hat_initial=None):
        self.config = config
        self.batch = batch
        shape = (batch,)
        self.gain = np.broadcast_to(np.asarray(config.gain if gain is None else gain, float), shape).copy()
        self.amplitude = np.broadcast_to(
            np.asarray(config.amplitude if amplitude is None else amplitude, float), shape).copy()
        self.delta_hat_initial = np.broadcast_to(np.clip(np.asarray(
            config.delta_hat_initial if delta_hat_initial is None else delta_hat_initial, float),
            config.delta_hat_min, config.delta_hat_max), shape).copy()
        # cos(2πj/L), j = 0…L−1: d1 and d2 are table look-ups (k mod L), no trig per step.
        self._cosine = np.cos(2.0 * np.pi * np.arange(config.period) / config.period)
        self._cost = MovingSum(config.cost_window, batch)
        self._mopp = MovingSum(config.period, batch)
        self.enabled = True
        self.k = 0
        self.delta_hat = self.delta_hat_initial.copy()
        self.delta = self._applied(0)

    # -- signals ---------------------------------------------------------------------------
    def dither(self, k: int) -> np.ndarray:
        """d1(k) = a cos(2πk/L) (eq 3.4)."""
        return self.amplitude * self._cosine[k % self.config.period]

    def demodulation(self, k: int) -> np.ndarray:
        """d2(k) = a cos(2π(k − φ)/L) (eq 3.9)."""
        return self.amplitude * self._cosine[(k - self.config.phase) % self.config.period]

    def active(self, k: int) -> bool:
        """Dither and integrator are on at step k."""
        start = self.config.start_step
        return self.enabled and start >= 0 and k >= start

    def _applied(self, k: int) -> np.ndarray:
        """δ(k) = δ̂(k) + d1(k) while active (eq 3.5), δ̂(k) otherwise."""
        if self.active(k):
            return self.delta_hat + self.dither(k)
        return self.delta_hat.copy()

    # -- commands --------------------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        """Turn adaptation on/off; off holds δ̂ and removes the dither (δ = δ̂)."""
        if enabled and not self.enabled and self.config.mopp_fill == "restart":
            self._mopp.clear()
        self.enabled = bool(enabled)
        self.delta = self._applied(self.k)

    def reset(self) -> None:
        """δ̂ back to δ̂(0), cost and MOPP windows emptied; the sample index k keeps running."""
        self.delta_hat = self.delta_hat_initial.copy()
        self._cost.clear()
        self._mopp.clear()
        self.delta = self._applied(self.k)

    def skip(self) -> np.ndarray:
        """Advance the sample index without a θ sample (a rejected or missing θ(k)).

        δ̂ and the windows are held; the dither keeps its phase. Returns δ(k+1).
        """
        self.k += 1
        self.delta = self._applied(self.k)
        return self.delta

    # -- the step --------------------------------------------------------------------------
    def step(self, theta: np.ndarray, adapt: bool = True) -> SeekerOutput:
        """Consume θ(k); return δ(k+1), δ̂(k+1), J(k), ξ(k). ``adapt=False`` freezes δ̂ (stale θ)."""
        k = self.k
        cost = rms_cost(self._cost.push(theta * theta), self.config.cost_window)
        active = self.active(k)
        if active and k == self.config.start_step and self.config.mopp_fill == "restart":
            self._mopp.clear()
        if active or self.config.mopp_fill == "continuous":
            gradient = self._mopp.push(self.demodulation(k) * cost) / self.config.period
        else:
            gradient = np.zeros(self.batch)
        if active and adapt:
            self.delta_hat = np.minimum(np.maximum(self.delta_hat - self.gain * gradient,
                                                   self.config.delta_hat_min), self.config.delta_hat_max)
        self.k = k + 1
        self.delta = self._applied(self.k)
        return SeekerOutput(self.delta, self.delta_hat.copy(), cost, gradient)
