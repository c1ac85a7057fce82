"""Discrete-time extremum seeker (thesis §3.1, eqs 3.3–3.15), with a pluggable gradient estimator.

Per sample k, given θ(k):

* cost ``J(k) = sqrt(Σ θ(i)² / N)`` over the last N samples (eq 3.3; the printed sum
  i = k−N…k has N+1 terms, we use the N samples k−N+1…k so J is a true RMS);
* gradient estimate ``ξ(k)`` from the estimator selected by ``extremum_seeker.estimator``
  (:mod:`.estimators`; ``mopp``: demodulation, eq 3.9, and the MOPP filter, eq 3.11);
* integrator ``δ̂(k+1) = δ̂(k) − K ξ(k)`` (eq 3.15), clamped to [δ̂_min, δ̂_max]: the *state*
  is clamped (anti-windup), not only the output;
* applied parameter ``δ(k+1) = δ̂(k+1) + d1(k+1)``, ``d1(k) = a cos(2πk/L)`` (eqs 3.4, 3.5).

Dither and integrator run from ``start_step`` on (and while enabled); before that δ = δ̂.
The dither phase follows the global sample index k, as a Simulink source block does.

Stale θ: when θ has been silent longer than ``stale_periods`` samples (:meth:`ExtremumSeeker.theta_silent`,
called by whoever keeps the clock), adaptation freezes, and it resumes only once N fresh samples
have replaced the cost window's old ones, so J and ξ describe the plant as it is now.

All work per step is O(1): ring buffers with running sums. Every array has a leading batch
dimension.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ExtremumSeekerConfig
from .estimators import ESTIMATORS, Dither, MovingSum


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
        amplitude = np.broadcast_to(
            np.asarray(config.amplitude if amplitude is None else amplitude, float), shape).copy()
        self.delta_hat_initial = np.broadcast_to(np.clip(np.asarray(
            config.delta_hat_initial if delta_hat_initial is None else delta_hat_initial, float),
            config.delta_hat_min, config.delta_hat_max), shape).copy()
        self.dither_signal = Dither(amplitude, config.period)
        self.estimator = ESTIMATORS[config.estimator](config, batch, self.dither_signal)
        # Optional estimator hooks (MOPP has neither): ``perturbation(k)`` replaces the dither
        # d1(k) in δ = δ̂ + d1 (hold-and-measure probes); ``observe(k, θ)`` sees θ(k) before
        # ``estimate`` (limit-cycle period and J measured from θ, auto-tuning).
        self._perturbation = getattr(self.estimator, "perturbation", None)
        self._observe = getattr(self.estimator, "observe", None)
        self._cost = MovingSum(config.cost_window, batch)
        self.enabled = True
        self.stale = False         # θ silent too long: adaptation frozen until refilled
        self.refill = 0            # fresh θ samples still to take without adapting
        self.k = 0
        self.delta_hat = self.delta_hat_initial.copy()
        self.delta = self._applied(0)

    @property
    def amplitude(self) -> np.ndarray:
        return self.dither_signal.amplitude

    # -- signals ---------------------------------------------------------------------------
    def dither(self, k: int) -> np.ndarray:
        """d1(k) = a cos(2πk/L) (eq 3.4)."""
        return self.dither_signal.perturbation(k)

    def active(self, k: int) -> bool:
        """Dither and integrator are on at step k."""
        start = self.config.start_step
        return self.enabled and start >= 0 and k >= start

    def _applied(self, k: int) -> np.ndarray:
        """δ(k) = δ̂(k) + d1(k) while active (eq 3.5), δ̂(k) otherwise."""
        if self.active(k):
            if self._perturbation is not None:
                return self.delta_hat + self._perturbation(k)
            return self.delta_hat + self.dither(k)
        return self.delta_hat.copy()

    # -- commands --------------------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        """Turn adaptation on/off; off holds δ̂ and removes the dither (δ = δ̂)."""
        if enabled and not self.enabled:
            self.estimator.activate()
        self.enabled = bool(enabled)
        self.delta = self._applied(self.k)

    def reset(self) -> None:
        """δ̂ back to δ̂(0), cost window and estimator emptied; the sample index k keeps running."""
        self.delta_hat = self.delta_hat_initial.copy()
        self._cost.clear()
        self.estimator.reset()
        self.delta = self._applied(self.k)

    def skip(self) -> np.ndarray:
        """Advance the sample index without a θ sample (a rejected or missing θ(k)).

        δ̂ and the windows are held; the dither keeps its phase. Returns δ(k+1).
        """
        self.k += 1
        self.delta = self._applied(self.k)
        return self.delta

    def accepts(self, theta: float) -> bool:
        """θ is a sample the seeker can use: finite and within ±``theta_limit`` (a diverging plant
        or a stray publisher can send 1e308, whose square would make J infinite)."""
        return bool(abs(theta) <= self.config.theta_limit)         # False for NaN too

    def resume(self, delta_hat: float) -> None:
        """Continue from an estimate kept by an earlier run (clamped to the anti-windup bounds);
        :meth:`reset` still returns to δ̂(0)."""
        self.delta_hat = np.clip(np.full(self.batch, float(delta_hat)), self.config.delta_hat_min,
                                 self.config.delta_hat_max)
        self.delta = self._applied(self.k)

    def theta_silent(self, silent_s: float) -> bool:
        """θ has been silent for ``silent_s`` seconds: past ``stale_periods`` samples, freeze
        adaptation until N fresh samples have refilled the cost window. True when this call
        froze it."""
        if self.stale or silent_s <= self.config.stale_after_s:
            return False
        self.stale = True
        self.refill = self.config.cost_window
        return True

    # -- the step --------------------------------------------------------------------------
    def step(self, theta: np.ndarray, adapt: bool = True) -> SeekerOutput:
        """Consume θ(k); return δ(k+1), δ̂(k+1), J(k), ξ(k). ``adapt=False`` freezes δ̂."""
        k = self.k
        self.stale = False
        if self.refill:
            self.refill -= 1
            adapt = False
        cost = rms_cost(self._cost.push(theta * theta), self.config.cost_window)
        active = self.active(k)
        if active and k == self.config.start_step:
            self.estimator.activate()
        if self._observe is not None:
            self._observe(k, theta)
        gradient = self.estimator.estimate(k, cost, self.delta, active)
        if active and adapt:
            self.delta_hat = np.minimum(np.maximum(self.delta_hat - self.gain * gradient,
                                                   self.config.delta_hat_min), self.config.delta_hat_max)
        self.k = k + 1
        self.delta = self._applied(self.k)
        return SeekerOutput(self.delta, self.delta_hat.copy(), cost, gradient)
