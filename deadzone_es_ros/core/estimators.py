"""Gradient estimators of the extremum seeker: one small interface, a registry, MOPP as printed.

A gradient estimator turns the cost sequence J(k) (and the parameter δ(k) it was measured
at) into an estimate ξ(k) of dJ/dδ̂ for the integrator δ̂(k+1) = δ̂(k) − K ξ(k) (eq 3.15).
It may use only J and the δ the seeker applied — never the true δ or the plant model.
Every array has a leading batch dimension (one row per run).

The interface (:class:`GradientEstimator`)::

    estimate(k, cost, delta, active) -> ξ(k)   # once per sample
    activate()                                  # the ES starts, or is enabled again
    reset()                                     # forget everything (the seeker's reset)

:data:`ESTIMATORS` maps the names of the parameter ``extremum_seeker.estimator`` to factories
``(config, batch, dither) -> GradientEstimator``; :func:`register_estimator` adds one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Protocol

import numpy as np

if TYPE_CHECKING:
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

    def clear(self) -> None:
        self.buffer[:] = 0.0
        self.total[:] = 0.0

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


class Dither:
    """The sinusoidal perturbation of period L and amplitude a (per row): a cosine table, so
    d1 and d2 are look-ups (k mod L), with no trigonometry per step."""

    def __init__(self, amplitude: np.ndarray, period: int):
        self.amplitude = amplitude
        self.period = period
        self._cosine = np.cos(2.0 * np.pi * np.arange(period) / period)

    def perturbation(self, k: int) -> np.ndarray:
        """d1(k) = a cos(2πk/L) (eq 3.4)."""
        return self.amplitude * self._cosine[k % self.period]

    def demodulation(self, k: int, phase: int) -> np.ndarray:
        """d2(k) = a cos(2π(k − φ)/L) (eq 3.9)."""
        return self.amplitude * self._cosine[(k - phase) % self.period]


class GradientEstimator(Protocol):
    """What the extremum seeker needs from a gradient estimator."""

    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        """ξ(k) from J(k), measured with δ(k) applied; ``active``: dither and integrator are on."""

    def activate(self) -> None:
        """The ES starts at this sample, or is enabled again."""

    def reset(self) -> None:
        """Forget every past sample."""


class MoppEstimator:
    """Demodulation and the mean-over-perturbation-period filter, as printed (§3.1).

    ξ(k) = Σ d2(j) J(j) / L over the last L samples (eqs 3.9–3.11), a FIR moving average.
    Window policy (``mopp_fill``):

    * ``continuous`` — d2·J enters the window from k = 0, ES on or off, so ξ is a full-period
      average from the first active step (a free-running FIR block, as in the thesis's Simulink);
    * ``restart`` — the window is emptied when the ES starts (and when it is enabled again);
      the partial sum is still divided by L, so ξ ramps up during the first period.
    """

    def __init__(self, config: "ExtremumSeekerConfig", batch: int, dither: Dither):
        self.period = config.period
        self.phase = config.phase
        self.fill = config.mopp_fill
        self.dither = dither
        self._window = MovingSum(config.period, batch)
        self._zero = np.zeros(batch)

    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        if active or self.fill == "continuous":
            return self._window.push(self.dither.demodulation(k, self.phase) * cost) / self.period
        return self._zero.copy()

    def activate(self) -> None:
        if self.fill == "restart":
            self._window.clear()

    def reset(self) -> None:
        self._window.clear()


EstimatorFactory = Callable[["ExtremumSeekerConfig", int, Dither], GradientEstimator]

#: name -> factory; the choices of ``extremum_seeker.estimator``.
ESTIMATORS: dict[str, EstimatorFactory] = {}


def register_estimator(name: str, factory: EstimatorFactory) -> None:
    """Make a gradient estimator selectable by ``extremum_seeker.estimator: <name>``."""
    ESTIMATORS[name] = factory


register_estimator("mopp", MoppEstimator)
