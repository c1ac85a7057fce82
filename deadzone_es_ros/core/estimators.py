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

from typing import TYPE_CHECKING, Any, Callable, Mapping, Protocol

import numpy as np

if TYPE_CHECKING:
    from .config import ExtremumSeekerConfig


class MovingSum:
    """Running sum of the last ``window`` values per batch row, O(1) per push.

    The sum is recomputed from the buffer each time the ring wraps, which bounds rounding
    drift to one window's worth of additions. The re-sum adds the buffer left to right
    (``np.add.accumulate``, strictly sequential, not numpy's pairwise ``sum``), the order of
    :func:`.kernels.moving_sum_push`.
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
            self.total = np.add.accumulate(self.buffer, axis=1)[:, -1]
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


def _lowpass_coefficient(ratio: float, period: int) -> float:
    """Forward-Euler coefficient of a first-order low-pass at ``ratio`` times the dither
    frequency 1/L: α = 1 − exp(−2π·ratio/L), in (0, 1)."""
    return float(-np.expm1(-2.0 * np.pi * ratio / period))


class HighPassEstimator:
    """Classic ES demodulation (Krstić–Wang style), discrete: high-pass J, multiply by the
    demodulation signal, low-pass the product.

    η(k+1) = η(k) + α_h (J(k) − η(k)) (the DC part of J), x(k) = (2/a²) d2(k) (J(k) − η(k)),
    ξ(k+1) = ξ(k) + α_l (x(k) − ξ(k)). The 2/a² scaling makes ξ ≈ dJ/dδ (for a phase-aligned
    d2), so K is a rate [δ per sample per unit slope], independent of a. The filter states
    follow J from k = 0 (as MOPP's ``continuous`` window); ``activate`` keeps them,
    ``reset`` clears them.
    """

    def __init__(self, config: "ExtremumSeekerConfig", batch: int, dither: Dither):
        self.dither = dither
        self.phase = config.phase
        self.alpha_high = _lowpass_coefficient(config.highpass_ratio, config.period)
        self.alpha_low = _lowpass_coefficient(config.lowpass_ratio, config.period)
        self._scale = 2.0 / (dither.amplitude * dither.amplitude)
        self._mean = np.zeros(batch)
        self._xi = np.zeros(batch)
        self._primed = False

    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        if not self._primed:                       # start the DC estimate at J, not at 0
            self._mean = cost.copy()
            self._primed = True
        high = cost - self._mean
        self._mean = self._mean + self.alpha_high * high
        product = self._scale * self.dither.demodulation(k, self.phase) * high
        self._xi = self._xi + self.alpha_low * (product - self._xi)
        return self._xi.copy()

    def activate(self) -> None:
        pass

    def reset(self) -> None:
        self._mean[:] = 0.0
        self._xi[:] = 0.0
        self._primed = False


class NewtonEstimator(HighPassEstimator):
    """Newton-based ES (after Ghaffari, Krstić & Nešić, Automatica 2012), discrete.

    Gradient G and Hessian H are demodulated from the high-passed J with
    M(k) = (2/a) c(k) and N(k) = (16/a²)(c(k)² − 1/2), c(k) = cos(2π(k − φ)/L), each low-passed;
    the inverse Hessian Γ follows the Riccati filter Γ ← Γ + α_r (Γ − Γ² H), clamped to
    [0, gamma_max] (a V-shaped J has no Hessian away from its kink); ξ = Γ G, so the integrator
    takes a Newton step at rate K [per sample].
    """

    def __init__(self, config: "ExtremumSeekerConfig", batch: int, dither: Dither):
        super().__init__(config, batch, dither)
        self.alpha_riccati = _lowpass_coefficient(config.riccati_rate, config.period)
        self.gamma_max = config.gamma_max
        self._gradient = np.zeros(batch)
        self._hessian = np.zeros(batch)
        self._gamma = np.full(batch, 1.0)
        self.hessian = self._hessian          # published read-only views
        self.gamma = self._gamma

    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        if not self._primed:
            self._mean = cost.copy()
            self._primed = True
        high = cost - self._mean
        self._mean = self._mean + self.alpha_high * high
        c = self.dither.demodulation(k, self.phase) / self.dither.amplitude
        a = self.dither.amplitude
        self._gradient = self._gradient + self.alpha_low * ((2.0 / a) * c * high - self._gradient)
        self._hessian = self._hessian + self.alpha_low * (
            (16.0 / (a * a)) * (c * c - 0.5) * high - self._hessian)
        if active:
            gamma = self._gamma + self.alpha_riccati * (self._gamma - self._gamma * self._gamma * self._hessian)
            self._gamma = np.minimum(np.maximum(gamma, 0.0), self.gamma_max)
        self.hessian, self.gamma = self._hessian, self._gamma
        return self._gamma * self._gradient

    def reset(self) -> None:
        super().reset()
        self._gradient[:] = 0.0
        self._hessian[:] = 0.0
        self._gamma[:] = 1.0


class LeastSquaresEstimator:
    """Slope of a least-squares line J ≈ c0 + ξ δ over a sliding window of W samples.

    J(k) is paired with the δ applied φ samples earlier (the loop's delay, as MOPP's d2);
    four running sums (Σx, Σy, Σxy, Σx²) make it O(1) per step. ξ is dJ/dδ itself (no a²/2),
    so K is a rate [δ per sample per unit slope]. With ``auto_tune`` the window is rounded up
    to whole limit-cycle periods (measured from θ before the start), so the limit cycle's own
    ripple in J averages out of the fit. Windows fill from k = 0; ``reset`` empties them.
    """

    def __init__(self, config: "ExtremumSeekerConfig", batch: int, dither: Dither):
        self.config = config
        self.batch = batch
        self.phase = config.phase
        self._delays = np.zeros((batch, config.phase + 1))
        self._meter = PeriodMeter(config, batch) if config.auto_tune else None
        self._build(config.lsq_window or config.period)

    def _build(self, window: int) -> None:
        self.window = int(window)
        self._sums = [MovingSum(self.window, self.batch) for _ in range(4)]
        self._count = 0

    def observe(self, k: int, theta: np.ndarray) -> None:
        if self._meter is not None:
            self._meter.push(theta)

    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        i = k % self._delays.shape[1]
        self._delays[:, i] = delta
        x = self._delays[:, (k - self.phase) % self._delays.shape[1]]
        sx, sy, sxy, sxx = (s.push(v) for s, v in zip(self._sums, (x, cost, x * cost, x * x)))
        self._count = min(self._count + 1, self.window)
        n = float(self._count)
        variance = n * sxx - sx * sx
        covariance = n * sxy - sx * sy
        tiny = 1e-12 * np.maximum(n * sxx, 1e-300)
        return np.where(variance > tiny, covariance / np.where(variance > tiny, variance, 1.0), 0.0)

    def activate(self) -> None:
        if self._meter is not None:
            period = int(np.max(self._meter.periods(self.config.cost_window)))
            base = self.config.lsq_window or self.config.period
            window = max(period, int(np.ceil(base / period)) * period)
            if window != self.window:
                self._build(window)

    def reset(self) -> None:
        for s in self._sums:
            s.clear()
        self._delays[:] = 0.0
        self._count = 0
        if self._meter is not None:
            self._meter.clear()


class PeriodMeter:
    """The last ``auto_window`` samples of θ per row, and what §3.2 asks to check from them
    before designing the ES: the limit cycle's period (autocorrelation peak) and its RMS."""

    def __init__(self, config: "ExtremumSeekerConfig", batch: int):
        self.size = max(int(config.auto_window), 4)
        self.buffer = np.zeros((batch, self.size))
        self.count = 0
        self.index = 0
        self.min_period = max(10, config.cost_window // 5)

    def clear(self) -> None:
        self.buffer[:] = 0.0
        self.count = 0
        self.index = 0

    def push(self, theta: np.ndarray) -> None:
        self.buffer[:, self.index] = theta
        self.index = (self.index + 1) % self.size
        self.count = min(self.count + 1, self.size)

    def recent(self) -> np.ndarray:
        """The stored samples, oldest first, shape (batch, count)."""
        ordered = np.roll(self.buffer, -self.index, axis=1)
        return ordered[:, self.size - self.count:]

    def periods(self, fallback: int) -> np.ndarray:
        """Per row, the lag of the highest autocorrelation peak after its first zero crossing
        (at least ``min_period`` samples, at most half the window); ``fallback`` where θ shows
        no clear periodic motion (peak below 0.5, or no motion at all)."""
        x = self.recent()
        out = np.full(x.shape[0], int(fallback))
        n = x.shape[1]
        if n < 4 * self.min_period:
            return out
        x = 0.5 * (x[:, 1:] + x[:, :-1])          # no period-2 chatter (over-compensation's relay)
        x = x - x.mean(axis=1, keepdims=True)
        n = x.shape[1]
        size = 1 << int(np.ceil(np.log2(2 * n)))
        spectrum = np.fft.rfft(x, size, axis=1)
        r = np.fft.irfft(spectrum * np.conj(spectrum), size, axis=1)[:, :n // 2]
        for row in range(x.shape[0]):
            if not r[row, 0] > 1e-300:
                continue
            rho = r[row] / r[row, 0]
            negative = np.nonzero(rho < 0.0)[0]
            if negative.size == 0:
                continue
            first = int(negative[0])
            lag = first + int(np.argmax(rho[first:]))
            if rho[lag] >= 0.5 and self.min_period <= lag < n // 2 - 1:
                out[row] = lag
        return out

    def rms(self, samples: np.ndarray) -> np.ndarray:
        """RMS of θ over the last ``samples[row]`` stored samples of each row (NaN if fewer)."""
        x = self.recent()
        out = np.full(x.shape[0], np.nan)
        for row, m in enumerate(samples):
            if 0 < m <= x.shape[1]:
                out[row] = np.sqrt(np.mean(x[row, -int(m):] ** 2))
        return out


class SecantEstimator:
    """Hold-and-measure ES for periodic steady states (in the spirit of Haring et al.'s
    sampled-data PSS scheme): δ is held for whole limit-cycle periods, J measured, then δ̂ steps.

    Each hold lasts S + M samples, S = ``hold_settle``·P to let the loop settle, then
    M = ``hold_measure``·P over which J = RMS(θ) is measured (whole periods, so the limit cycle's
    own ripple is gone). With ``hold_tolerance`` > 0 the hold goes on, block of M after block
    of M, until two consecutive blocks agree within that relative tolerance (the periodic
    steady state is reached; at most ``hold_max`` blocks): short where the loop settles at
    once, long where a δ change leaves a slow transient (over-compensation). P is ``hold_period`` (0: the cost window N) or, with ``auto_tune``, the
    period measured from θ before the start; J(δ̂0) is then also taken from that window, which
    saves the first hold. After each hold the measured (δ, J) joins a short memory and δ̂ jumps
    to where the secant through the nearest points reaches J = 0 — J is a V around δ* (the limit
    cycle's amplitude is proportional to |δ* − δ̂|, on each side with its own slope), so two
    points on one side locate δ* whatever the slopes are; with points on both sides the nearer
    of the two one-sided estimates is taken. With a single point the next hold probes
    δ̂ + ``probe_step`` (the only time δ differs from δ̂). Steps are bounded by ``step_limit``.

    ξ(k) is the step δ̂ − δ̂_next on the sample a hold ends and 0 elsewhere, so K is the fraction
    of the step taken (K = 1: the full secant step). It uses only θ (J) and the δ applied.
    """

    MEMORY = 6

    def __init__(self, config: "ExtremumSeekerConfig", batch: int, dither: Dither):
        self.config = config
        self.batch = batch
        self._meter = PeriodMeter(config, batch)
        self._zero = np.zeros(batch)
        self._theta = np.zeros(batch)
        self.reset()

    # -- the optional hooks of the interface ------------------------------------------------
    def observe(self, k: int, theta: np.ndarray) -> None:
        self._theta = theta
        self._meter.push(theta)

    def perturbation(self, k: int) -> np.ndarray:
        return self.offset.copy()

    # -- GradientEstimator ---------------------------------------------------------------------
    def reset(self) -> None:
        c = self.config
        self.period = np.full(self.batch, int(c.hold_period or c.cost_window))
        self.offset = np.zeros(self.batch)
        self.points: list[list[tuple[float, float]]] = [[] for _ in range(self.batch)]
        self.hold_index = np.zeros(self.batch)      # holds completed (published)
        self._t = np.zeros(self.batch, dtype=int)
        self._sum_sq = np.zeros(self.batch)
        self._sum_delta = np.zeros(self.batch)
        self._n = np.zeros(self.batch, dtype=int)
        self._started = False
        self._pre_delta = np.full(self.batch, np.nan)
        self._meter.clear()
        self._set_lengths()

    def _set_lengths(self) -> None:
        c = self.config
        self._measure = np.maximum(self.period * c.hold_measure, 1)
        self._settle = np.round(self.period * c.hold_settle).astype(int)
        self._length = self._settle + self._measure
        self._block_end = self._length.copy()
        self._previous = np.full(self.batch, np.nan)
        self._blocks = np.zeros(self.batch, dtype=int)

    def _new_hold(self, row: int) -> None:
        self._block_end[row] = self._length[row]
        self._previous[row] = np.nan
        self._blocks[row] = 0

    def activate(self) -> None:
        """Start (again): measure P and J(δ̂) from the θ seen so far (``auto_tune``), restart holds."""
        c = self.config
        self._started = True
        self.offset[:] = 0.0
        self._t[:] = 0
        self._sum_sq[:] = 0.0
        self._sum_delta[:] = 0.0
        self._n[:] = 0
        self.points = [[] for _ in range(self.batch)]
        self._set_lengths()
        if not c.auto_tune:
            return
        self.period = self._meter.periods(int(c.hold_period or c.cost_window))
        self._set_lengths()
        level = self._meter.rms(self._length)        # a whole hold's worth of samples: settled
        level = np.where(np.isfinite(level), self._meter.rms(self._measure), np.nan)
        for row in range(self.batch):
            if np.isfinite(level[row]) and np.isfinite(self._pre_delta[row]):
                self.points[row].append((float(self._pre_delta[row]), float(level[row])))
                self._plan(row, float(self._pre_delta[row]))

    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        if not active:
            self._pre_delta = delta.copy()           # δ = δ̂ before the start: J(δ̂0)'s argument
            return self._zero.copy()
        if not self._started:                        # reset while active: start without history
            self._pre_delta = delta.copy()
            self._started = True
        t = self._t + 1
        measuring = t > self._settle
        self._sum_sq = self._sum_sq + np.where(measuring, self._theta * self._theta, 0.0)
        self._sum_delta = self._sum_delta + np.where(measuring, delta, 0.0)
        self._n = self._n + measuring
        xi = self._zero.copy()
        tolerance, most = self.config.hold_tolerance, self.config.hold_max
        for row in np.nonzero(t >= self._block_end)[0]:
            level = float(np.sqrt(self._sum_sq[row] / self._n[row]))
            applied = float(self._sum_delta[row] / self._n[row])
            self._sum_sq[row] = self._sum_delta[row] = 0.0
            self._n[row] = 0
            previous = self._previous[row]
            self._blocks[row] += 1
            settled = (tolerance <= 0.0 or self._blocks[row] >= most
                       or abs(level - previous) <= tolerance * max(level, previous))
            if not settled:                          # still a transient: measure one more block
                self._previous[row] = level
                self._block_end[row] += self._measure[row]
                continue
            remember(self.points[row], applied, level, self.MEMORY)
            xi[row] = self._plan(row, applied - float(self.offset[row]))
            self.hold_index[row] += 1
            t[row] = 0
            self._new_hold(row)
        self._t = t
        return xi

    # -- the decision ---------------------------------------------------------------------------
    def _plan(self, row: int, delta_hat: float) -> float:
        """Choose the next hold from the memory of row ``row``; return ξ = δ̂ − δ̂_next."""
        c = self.config
        points = self.points[row]
        if len(points) == 1:                         # one point: probe beside it (again)
            step = c.probe_step if delta_hat + c.probe_step <= c.delta_hat_max else -c.probe_step
            self.offset[row] = step
            return 0.0
        self.offset[row] = 0.0
        target = secant_target(points, c.step_limit)
        target = min(max(target, c.delta_hat_min), c.delta_hat_max)
        return delta_hat - target


class EdgeEstimator(SecantEstimator):
    """Noise-aware, tracking hold-and-measure seeker for a dead-zone map with a flat side (issue 20).

    The holds are the secant's (δ held for whole limit-cycle periods P, settle, then blocks of
    M = ``hold_measure``·P samples, J = RMS(θ) per block, P auto-tuned from θ). What differs is
    what a hold's J is trusted for:

    * **The noise of J is measured.** Each hold has at least two blocks; differences of repeated
      blocks at one δ give σ = 1.4826·median|ΔJ|/√2 over the last ``NOISE_PAIRS`` pairs (robust
      to the odd outlier). Pairs come from the θ before the start (``auto_tune``: whole periods
      at δ̂0), from blocks after the first of a hold, and from holds at an unchanged δ; the first
      block after a move is never paired (its transient is not noise). A hold ends when its last
      two blocks do not differ significantly (the test below), at most ``hold_max`` blocks;
      its J is the mean of its last two blocks.
    * **A difference counts only when significant.** J_a and J_b (each the mean of two blocks)
      differ when |J_a − J_b| > max(z·σ·√(1/2 + 1/2), ``hold_tolerance``·max(J_a, J_b),
      5·10⁻³·the largest J measured), with z = Φ⁻¹(1 − ``significance``) (one-sided; 0.01:
      z = 2.33).
    * **Flat means less compensation.** Among points J cannot tell apart from the lowest, the one
      with the least δ is the reference b. With nothing significantly higher below b, δ̂ steps
      down from b by the full ``step_limit`` until converged once, then by 2·``edge_margin``,
      doubled after every flat step. The first move (planned from J(δ̂0) before the start) is
      taken on the first sample, so the first hold is at δ̂ itself.
    * **The prior slope** ``edge_slope`` (model knowledge: the static map's steep side, 0.025 in
      the table for the physical model, 0.057 the clmoesp preset; 0 = none, model-free): one
      point (δ_l, J_l) below b then gives the edge δ_l + J_l/s; a learned slope is kept within a
      factor 2 of it (a J difference measured while δ* drifted is no slope); a J difference of
      ¼·s·``edge_margin`` is always resolved.
    * **The edge from the steep side.** Points below b are significantly higher (δ̂ < δ*, the
      limit cycle is back). From the nearest two of them (or the nearest and the remembered
      steep-side slope; the two at least 1.5·``edge_margin`` apart) the secant reaches J = 0 at
      the edge e; δ̂ goes to min(e, b) +
      ``edge_margin`` (just above the edge). With one point and no slope, bisection.
    * **V-shaped maps** (CL-MOESP): a significantly higher point above b gives the right-branch
      secant δ_b − J_b/s_r, as the secant estimator does — unless b's hold ended at ``hold_max``
      with J still falling (a transient: J is only an upper bound), when δ̂ steps down by
      2·``edge_margin`` instead.
    * **Tracking.** Converged, δ̂ stays and is re-measured every hold. A re-measurement that
      differs significantly from the last one at the same δ means the map has moved: every other
      point is forgotten (the remembered slope is kept); significant means here also by a factor
      of 2 or more (the spread of J on the steep side grows with J). If J rose, δ̂ moves up to
      the edge the slope predicts; after ``watch_holds`` quiet holds δ̂ probes 1.5·``edge_margin``
      below the predicted edge (at most 2.5 margins below δ̂: inside ±0.1 of δ* for margin
      0.04), and a flat probe
      (``edge_margin`` or more below the predicted edge) makes the points below it stale (δ* went
      down; so does, once converged, a flat probe below every earlier flat point; a newer raised
      point above the flat ones makes those stale instead: δ* went up):
      they are forgotten and the
      descent resumes, in steps of 2·``edge_margin`` (doubled while flat) once converged. A
      probe below the edge whose J is still growing at ``hold_max`` (a limit cycle building up
      from rest, noise-free) is not taken for flat: δ̂ returns to the edge. Every move is at most ``step_limit``, so a jump never lands more than the
      step limit below δ*; δ̂ stays within the anti-windup bounds (the seeker clamps it).
    * **The edge's drift** (``edge_drift_max`` > 0; robust.yaml 0.01 per s): successive edge
      estimates at known times give a drift rate (:meth:`_fix`); the remembered points move with
      it at every hold, δ̂ goes to the predicted edge + ``edge_margin`` led by one block, and the
      edge is re-measured at least every ``watch_holds`` holds. A rate of 0 (the table's default,
      or no significant drift) is the behaviour without it, operation for operation.
    """

    NOISE_PAIRS = 20
    #: edge estimates in the drift line (``edge_drift_max``)
    FIXES = 4
    FIXES_MIN = 3
    #: an edge estimate only from a point at most this many ``edge_margin`` below the edge
    FIX_REACH = 6.0
    #: differences below this fraction of the largest J measured are not resolved (noise-free
    #: runs: the flat side's 1e-6 J is below a move's transient)
    RESOLUTION = 5e-3

    def __init__(self, config: "ExtremumSeekerConfig", batch: int, dither: Dither):
        from scipy.special import ndtri

        self.z = float(ndtri(1.0 - config.significance))
        super().__init__(config, batch, dither)

    def reset(self) -> None:
        super().reset()
        self._forget_all()

    def _forget_all(self) -> None:
        self.pairs: list[list[float]] = [[] for _ in range(self.batch)]
        prior = float(self.config.edge_slope)           # model knowledge (0: none, learn it)
        self.slope = np.full(self.batch, prior if prior > 0.0 else np.nan)  # steep-side dJ/dδ (> 0), remembered
        self.down = np.zeros(self.batch)                # consecutive flat steps down
        self.quiet = np.zeros(self.batch, dtype=int)    # holds in a row without a move
        self.tracking = np.zeros(self.batch, dtype=bool)  # converged once: descents in small steps
        self._still = np.zeros(self.batch, dtype=bool)    # this hold's δ is the previous hold's
        self._falling = np.full(self.batch, np.nan)       # δ of the last hold if its J was still falling
        self._fresh = np.zeros(self.batch, dtype=bool)     # the last hold measured a new δ
        self._blocks_j: list[list[float]] = [[] for _ in range(self.batch)]
        self.noise = np.full(self.batch, np.nan)        # σ_J (published)
        self.scale = np.zeros(self.batch)               # largest J measured
        self.fixes: list[list[tuple[float, float]]] = [[] for _ in range(self.batch)]  # (sample, edge) estimates
        self.rate = np.zeros(self.batch)                # drift of the edge per sample (0: none significant)
        self._k_last = np.full(self.batch, np.nan)      # sample of the last decision (the memory's frame)
        self._shift = np.zeros(self.batch)              # the memory's shift at this decision (rate · Δk)
        self._fixed = np.zeros(self.batch, dtype=bool)  # this decision gave an edge estimate
        self._since_fix = np.zeros(self.batch, dtype=int)  # holds since the last edge estimate
        self._k = 0

    def activate(self) -> None:
        self._forget_all()
        self._pending = np.zeros(self.batch)            # the first move, taken on the first sample
        super().activate()
        if self.config.auto_tune:                   # repeated blocks of θ before the start: σ of J at δ̂0
            recent = self._meter.recent()
            for row in range(self.batch):
                m = int(self._measure[row])
                count = recent.shape[1] // m
                if count >= 2:
                    x = recent[row, recent.shape[1] - count * m:].reshape(count, m)
                    levels = np.sqrt(np.mean(x * x, axis=1))
                    self.pairs[row] = list(np.diff(levels)[-self.NOISE_PAIRS:])

    # -- statistics -------------------------------------------------------------------------------
    def _sigma(self, row: int) -> float:
        """Noise of one block's J: 1.4826·median|ΔJ|/√2 over the recent pairs of repeated blocks."""
        pairs = self.pairs[row]
        if len(pairs) < 3:
            return 0.0
        return float(1.4826 * np.median(np.abs(pairs)) / np.sqrt(2.0))

    def differs(self, row: int, a: float, b: float) -> bool:
        """J a and b differ significantly: by more than max(z·σ, ``hold_tolerance``·max(a, b),
        ``RESOLUTION``·the largest J measured)."""
        resolution = self.RESOLUTION * self.scale[row]
        if np.isfinite(self.slope[row]):   # an absolute scale: a quarter of J one edge_margin below the edge
            resolution = min(resolution, 0.25 * self.slope[row] * self.config.edge_margin)
        threshold = max(self.z * self._sigma(row), self.config.hold_tolerance * max(a, b), resolution)
        return abs(a - b) > threshold

    def _small(self, row: int, j: float) -> bool:
        """J is below half of what the steep side gives one ``edge_margin`` below the edge (the
        slope known): a point past the edge, whatever its transient or noise."""
        slope = self.slope[row]
        return bool(np.isfinite(slope) and j < 0.5 * slope * self.config.edge_margin)

    # -- the holds ----------------------------------------------------------------------------------
    def estimate(self, k: int, cost: np.ndarray, delta: np.ndarray, active: bool) -> np.ndarray:
        if not active:
            self._pre_delta = delta.copy()
            return self._zero.copy()
        if not self._started:
            self._pre_delta = delta.copy()
            self._started = True
        t = self._t + 1
        measuring = t > self._settle
        self._sum_sq = self._sum_sq + np.where(measuring, self._theta * self._theta, 0.0)
        self._sum_delta = self._sum_delta + np.where(measuring, delta, 0.0)
        self._n = self._n + measuring
        xi = self._zero.copy()
        self._k = int(k)
        pending = getattr(self, "_pending", None)
        if pending is not None and np.any(pending != 0.0):   # the first move (planned at activate)
            xi, self._pending = pending, np.zeros(self.batch)
            self._sum_delta = self._sum_delta - xi             # this sample's δ is the one applied next
        for row in np.nonzero(t >= self._block_end)[0]:
            level = float(np.sqrt(self._sum_sq[row] / self._n[row]))
            applied = float(self._sum_delta[row] / self._n[row])
            self._sum_sq[row] = self._sum_delta[row] = 0.0
            self._n[row] = 0
            blocks = self._blocks_j[row]
            blocks.append(level)
            if len(blocks) >= 3 or (len(blocks) == 2 and self._still[row]):
                pairs = self.pairs[row]          # repeated blocks at one δ, the move's transient excluded
                pairs.append(blocks[-1] - blocks[-2])
                del pairs[:-self.NOISE_PAIRS]
            agree = len(blocks) >= 2 and not self.differs(row, blocks[-1], blocks[-2])
            if not agree and len(blocks) < self.config.hold_max:
                self._block_end[row] += self._measure[row]
                continue
            # J still falling at hold_max: a transient, J is only an upper bound of the steady value
            self._falling[row] = applied if not agree and blocks[-1] < blocks[-2] else np.nan
            rising = not agree and blocks[-1] > blocks[-2]     # a limit cycle still building up
            value = 0.5 * (blocks[-1] + blocks[-2])
            self._blocks_j[row] = []
            self.noise[row] = self._sigma(row)
            offset = float(self.offset[row])
            xi[row] = self._decide(row, applied, value, applied - offset, rising)
            self._still[row] = xi[row] == 0.0 and offset == float(self.offset[row])
            self.hold_index[row] += 1
            t[row] = 0
            self._new_hold(row)
        self._t = t
        return xi

    def _plan(self, row: int, delta_hat: float) -> float:
        """The first decision, from J(δ̂0) measured before the start (``auto_tune``): δ̂ moves
        on the first sample of ES (ξ then), so the first hold is at δ̂ itself."""
        self.scale[row] = max([self.scale[row]] + [j for _, j in self.points[row]])
        self._pending[row] = self._next(row, delta_hat)
        self.offset[row] = 0.0
        return 0.0

    # -- the decision -------------------------------------------------------------------------------
    def _decide(self, row: int, applied: float, value: float, delta_hat: float, rising: bool = False) -> float:
        self.scale[row] = max(self.scale[row], value)
        points = self.points[row]
        old = [p for p in points if abs(p[0] - applied) <= 1e-6]
        self._fixed[row] = False
        self._since_fix[row] += 1
        shift = self.rate[row] * (self._k - self._k_last[row]) if np.isfinite(self._k_last[row]) else 0.0
        self._k_last[row] = self._k
        self._shift[row] = shift
        if shift != 0.0:                  # the map drifts: the remembered points move with it
            points[:] = [(d + shift, j) for d, j in points]
            self._falling[row] = self._falling[row] + shift
            # the last hold's point, moved with the edge (the holds' lengths differ: within half a margin)
            old = [p for p in points if abs(p[0] - applied) <= 0.5 * self.config.edge_margin][-1:]
        if rising and value < self.RESOLUTION * self.scale[row] and points and applied < min(
                p[0] for p in points if not self.differs(
                row, p[1], min(q[1] for q in points))) - 1e-6:
            # J still growing below the flat points, and still unresolved: a limit cycle building
            # up from rest, not a flat map; not remembered, back to the edge
            return self._next(row, delta_hat)
        if (old and self.differs(row, value, old[0][1]) and not 0.5 < value / max(old[0][1], 1e-300) < 2.0
                and not self._small(row, max(value, old[0][1]))):
            # the map moved under a re-measurement (a significant change, by a factor of 2 or more)
            rose = value > old[0][1]
            points[:] = [(applied, value)]
            self.quiet[row] = 0
            self.offset[row] = 0.0
            if rose:                                        # δ* went up: to the predicted edge
                excess = np.sqrt(max(value * value - old[0][1] * old[0][1], 0.0))
                up = (excess / self.slope[row] + self.config.edge_margin if np.isfinite(self.slope[row])
                      else self.config.probe_step)            # at most probe_step: the next hold says more
                if np.isfinite(self.slope[row]) and excess / self.slope[row] <= self.FIX_REACH * self.config.edge_margin:
                    self._fix(row, applied + excess / self.slope[row])
                return self._move(row, delta_hat, applied + min(up, self.config.step_limit))
        self._fresh[row] = not old                          # a δ not measured before
        if shift != 0.0:   # drifting: a newer point supersedes the older ones it (nearly) repeats
            points[:] = [p for p in points if abs(p[0] - applied) > 0.5 * self.config.edge_margin]
        remember(points, applied, value, self.MEMORY)
        return self._next(row, delta_hat)

    def _fix(self, row: int, edge: float) -> None:
        """An edge estimate from the newest hold (at the centre of its last two blocks; from a point
        at most ``FIX_REACH`` margins below the edge). The edge's drift rate is the least-squares
        line through the last ``FIXES`` estimates (at least ``FIXES_MIN``) when they agree on it
        (residuals ≤ ½·``edge_margin``; otherwise the oldest are dropped: the drift changed) and
        it moved by at least one ``edge_margin`` over them (noise alone gives no rate), clamped to
        ±``edge_drift_max``. An estimate further than 3·``edge_margin`` (plus the largest drift
        since the last one) off the line is a step, not a drift: the estimates restart from it,
        with no rate."""
        c = self.config
        self._fixed[row] = True
        self._since_fix[row] = 0
        if c.edge_drift_max <= 0.0:
            return
        t = float(self._k - self._measure[row])
        fixes = self.fixes[row]
        if fixes:
            t0, e0 = fixes[-1]
            miss = abs(edge - (e0 + self.rate[row] * (t - t0)))
            # a step: further off than 3 margins plus the largest drift since the last estimate
            if miss > 3.0 * c.edge_margin + c.edge_drift_max * c.sample_time * (t - t0):
                fixes.clear()
        fixes.append((t, float(edge)))
        del fixes[:-self.FIXES]
        self.rate[row] = 0.0
        while len(fixes) >= self.FIXES_MIN:
            ts = np.array([f[0] for f in fixes])
            es = np.array([f[1] for f in fixes])
            if ts[-1] - ts[0] <= 0.0:
                return
            rate, offset = np.polyfit(ts - ts[0], es, 1)
            residual = np.abs(es - (offset + rate * (ts - ts[0]))).max()
            if residual > 0.5 * c.edge_margin:   # not on one line: the drift changed, the oldest goes
                del fixes[0]
                continue
            if abs(rate) * (ts[-1] - ts[0]) >= c.edge_margin:
                bound = c.edge_drift_max * c.sample_time
                self.rate[row] = float(min(max(rate, -bound), bound))
            return

    def _here(self, row: int, delta_hat: float, target: float) -> bool:
        """``target`` (before the drift's lead) is where δ̂ is, moved with the edge's drift."""
        shift = float(self._shift[row])
        lead = self.rate[row] * self._measure[row] if self.rate[row] != 0.0 else 0.0
        # drifting, the holds' lengths differ: "here" within a quarter margin
        return abs(target + lead - delta_hat - shift) <= (1e-9 if shift == 0.0 and lead == 0.0
                                                          else 0.25 * self.config.edge_margin)

    def _move(self, row: int, delta_hat: float, target: float) -> float:
        c = self.config
        if self.rate[row] != 0.0:        # lead the drift by one block (half the next hold)
            target = target + self.rate[row] * self._measure[row]
        target = min(max(target, delta_hat - c.step_limit, c.delta_hat_min), delta_hat + c.step_limit,
                     c.delta_hat_max)
        self.offset[row] = 0.0
        shift = float(self._shift[row])
        if abs(target - delta_hat - shift) <= (1e-9 if shift == 0.0 else 0.25 * c.edge_margin):
            self.quiet[row] += 1               # staying at the edge (moving with its drift)
            self.tracking[row] = True
            return 0.0 if shift == 0.0 else delta_hat - target
        self.quiet[row] = 0
        return delta_hat - target

    def _next(self, row: int, delta_hat: float) -> float:
        """Choose the next hold's δ̂ from the memory of row ``row``; return ξ = δ̂ − δ̂_next."""
        c = self.config
        pts = sorted(self.points[row])
        lowest = min(j for _, j in pts)
        flat = [p for p in pts if not self.differs(row, p[1], lowest)]
        db, jb = flat[0]                                     # least compensation J cannot tell from the best
        left = [p for p in pts if p[0] < db]                 # significantly higher, below b: δ̂ < δ*
        right = [p for p in pts if p[0] > db and self.differs(row, p[1], jb)]
        margin = c.edge_margin
        if left:
            dl, jl = left[-1]
            apart = [p for p in left if p[0] <= dl - 1.5 * margin]   # a second point far enough below
            if apart:
                dl2, jl2 = apart[-1]
                slope = (jl2 - jl) / (dl - dl2)
                if slope > 0.0:
                    prior = float(self.config.edge_slope)
                    # with a prior: a learned slope within a factor of 2 of it (a transient's J is no slope)
                    self.slope[row] = min(max(slope, 0.5 * prior), 2.0 * prior) if prior > 0.0 else slope
            b_flat = len(flat) > 1 or bool(right)            # b has a neighbour above: it is past the edge
            if b_flat and c.edge_slope <= 0.0 and np.isfinite(self.slope[row]) and jl > jb:
                # b is past the edge, so the edge is at most db: the slope is at least the chord's
                # (a slope learned from a transient's J would put the edge above b and send δ̂ up)
                self.slope[row] = max(self.slope[row], (jl - jb) / (db - dl))
            if np.isfinite(self.slope[row]):
                edge = dl + jl / self.slope[row]
                dn, jn = self.points[row][-1]
                if not self._fixed[row] and (dn, jn) in left and jn / self.slope[row] <= self.FIX_REACH * margin:
                    self._fix(row, dn + jn / self.slope[row])  # the newest hold is below the edge: an estimate
            elif not b_flat:                                 # b may still be on the steep side
                slope = (jl - jb) / (db - dl)
                edge = db + jb / slope if slope > 0.0 else db + c.probe_step
                if edge < db + margin:                       # b at or past the edge: it lies in (dl, db]
                    edge = None
            else:
                edge = None
            self.down[row] = 0
            newest = self.points[row][-1]
            older_flat = [p[0] for p in flat[1:] if p is not newest]
            if (self.tracking[row] and self._fresh[row] and abs(newest[0] - db) <= 1e-6 and older_flat
                    and db < min(older_flat) - 0.5 * margin):
                # converged, a probe found J flat below every earlier flat point: δ* went down,
                # the points below are stale
                self.points[row][:] = [p for p in self.points[row] if p[0] >= db - 1e-6]
                return self._next(row, delta_hat)
            if edge is not None and b_flat and db < edge - max(margin, 0.25 * (edge - dl)):
                # a flat point below the edge the points below predict: one side is stale. The
                # newest measurement wins: a flat probe → δ* went down, the points below are
                # forgotten; a raised point → δ* went up, the flat points below its edge are.
                newest = self.points[row][-1]
                if newest[0] >= db - 1e-6:
                    self.points[row][:] = [p for p in self.points[row] if p[0] >= db - 1e-6]
                else:
                    self.points[row][:] = [p for p in self.points[row] if p[0] <= dl + 1e-6 or p[0] > edge]
                    if np.isfinite(self.slope[row]):         # the raised point and the slope: the edge
                        return self._move(row, delta_hat, edge + margin)
                return self._next(row, delta_hat)
            if edge is None:                                 # one point below, none of the slope: bisect
                target = dl + 0.5 * (db - dl) if db - dl > 2.0 * margin else db
            else:
                edge = max(edge, dl)
                target = (min(edge, db) if b_flat else edge) + margin
                if b_flat and abs(target - db) < 0.5 * margin:
                    target = db
            if (self._here(row, delta_hat, target) and self.quiet[row] + 1 >= c.watch_holds
                    or self.rate[row] != 0.0 and self._since_fix[row] >= c.watch_holds):
                # (with a drift rate, the edge is re-measured at least every watch_holds holds)
                # watching: probe 2 margins below the edge (within the band), re-measuring it
                if edge is not None and edge - dl <= 4.0 * margin:
                    target = max(min(edge, db) - 1.5 * margin, delta_hat - 2.5 * margin)
                elif edge is not None:                       # an edge extrapolated from afar: below b
                    target = db - 1.5 * margin
                else:                                        # the edge lies in (dl, db]: between them
                    target = max(db - 2.0 * margin, 0.5 * (dl + db))
                target = min(target, delta_hat - 0.5 * margin)
            return self._move(row, delta_hat, target)
        # nothing significantly higher below b
        below = [p for p in pts if p[0] < delta_hat - 1e-6]
        # b's J was still falling: an upper bound only (unless below what the steep side gives one
        # margin below the edge: then b is past the edge, whatever the transient's tail)
        falling = abs(db - self._falling[row]) <= 1e-6 and not self._small(row, jb)
        if right and len(pts) >= 2 and not falling:          # a V: the right-branch secant
            dr, jr = right[0]
            slope = (jr - jb) / (dr - db)
            edge = db - jb / slope
            target = max(edge, db - c.step_limit) + margin
            if target >= db - 0.5 * margin:                  # the secant says "here": probe down anyway
                target = db - 2.0 * margin if not below else db
            return self._move(row, delta_hat, target)
        # flat: less compensation; a flat probe makes the points below it stale
        self.points[row][:] = [p for p in self.points[row] if p[0] >= db - 1e-6]
        # converged once, or b not settled: small steps; else the full step limit (one point
        # below the edge then gives the edge: with the slope, or by bisection)
        base = 2.0 * c.edge_margin if self.tracking[row] or falling else c.step_limit
        step = min(base * 2.0 ** self.down[row], c.step_limit)
        if db - step < c.delta_hat_min and db > c.delta_hat_min + 1e-9:
            step = db - c.delta_hat_min
        if db <= c.delta_hat_min + 1e-9:                     # at the lower bound: probe up once
            self.down[row] = 0
            if len(pts) == 1 and np.isfinite(self.slope[row]) and not self._small(row, jb):
                # below δ* (nothing lies below the bound): the slope gives the edge
                return self._move(row, delta_hat, db + jb / self.slope[row] + c.edge_margin)
            return self._move(row, delta_hat, db + c.probe_step if len(pts) == 1 else db)
        self.down[row] += 1
        return self._move(row, delta_hat, db - step)


def remember(points: list[tuple[float, float]], delta: float, cost: float, memory: int) -> None:
    """Add a measured (δ, J); a newer measurement at (nearly) the same δ replaces the older one,
    so the memory keeps ``memory`` distinct points."""
    points[:] = [p for p in points if abs(p[0] - delta) > 1e-6]
    points.append((delta, cost))
    del points[:-memory]


def secant_target(points: list[tuple[float, float]], step_limit: float) -> float:
    """Where J = 0 is expected, from measured points (δ_i, J_i) of a V-shaped J ≥ 0.

    b = the lowest point; the nearest points left (l) and right (r) of b are on the left and
    right branch. Each gives a one-sided secant estimate through b: δ_b + J_b/s_l (b left of δ*)
    and δ_b − J_b/s_r (b right of δ*), each bounded by the point on the other side; the nearer
    one not already measured is returned, at most ``step_limit`` from δ_b. Flat (s = 0): a full step away from the
    higher side.
    """
    pts = sorted(points)
    i = min(range(len(pts)), key=lambda j: (pts[j][1], -j))
    db, jb = pts[i]
    left = [p for p in pts if p[0] < db]
    right = [p for p in pts if p[0] > db]
    candidates = []
    if left:
        dl, jl = left[-1]
        slope = (jl - jb) / (db - dl)
        c = db + jb / slope if slope > 0 else db + step_limit
        candidates.append(min(c, right[0][0]) if right else c)
    if right:
        dr, jr = right[0]
        slope = (jr - jb) / (dr - db)
        c = db - jb / slope if slope > 0 else db - step_limit
        candidates.append(max(c, left[-1][0]) if left else c)
    if not candidates:
        return db
    candidates.sort(key=lambda c: abs(c - db))
    # A candidate on a point already measured (other than b) would repeat that hold forever:
    # take the other one-sided estimate, else bisect toward the nearer.
    fresh = [c for c in candidates if all(abs(c - p[0]) > 1e-3 for p in pts if p[0] != db)]
    target = fresh[0] if fresh else 0.5 * (db + candidates[0])
    return db + max(-step_limit, min(step_limit, target - db))


EstimatorFactory = Callable[["ExtremumSeekerConfig", int, Dither], GradientEstimator]

#: name -> factory; the choices of ``extremum_seeker.estimator``.
ESTIMATORS: dict[str, EstimatorFactory] = {}
#: name -> (parameter files loaded after the model's, overrides): the preset ``bench es`` and
#: ``study --estimator`` run the estimator with.
BENCH_PRESETS: dict[str, tuple[tuple[str, ...], dict]] = {}


def register_estimator(name: str, factory: EstimatorFactory,
                       bench_preset: tuple[tuple[str, ...], Mapping[str, Any]] | None = None) -> None:
    """Make a gradient estimator selectable by ``extremum_seeker.estimator: <name>``;
    ``bench_preset`` = (config files, overrides) for ``bench es`` (none: the model's files as they are)."""
    ESTIMATORS[name] = factory
    files, overrides = bench_preset or ((), {})
    BENCH_PRESETS[name] = (tuple(files), dict(overrides))


def unregister_estimator(name: str) -> None:
    """Take a registered estimator out again (its factory and its ``bench es`` preset)."""
    ESTIMATORS.pop(name, None)
    BENCH_PRESETS.pop(name, None)


def bench_preset(name: str) -> tuple[tuple[str, ...], dict]:
    """The registered ``bench es`` preset of estimator ``name`` (files, overrides)."""
    files, overrides = BENCH_PRESETS.get(name, ((), {}))
    return files, dict(overrides)


_DITHER = {"extremum_seeker.period": 600, "extremum_seeker.amplitude": 0.15, "extremum_seeker.phase": 100,
           "extremum_seeker.auto_tune": True}
register_estimator("mopp", MoppEstimator, ((), {}))                              # the thesis as printed
register_estimator("hpf", HighPassEstimator, ((), {**_DITHER, "extremum_seeker.gain": 0.03}))
register_estimator("newton", NewtonEstimator, ((), {**_DITHER, "extremum_seeker.gain": 0.01}))
register_estimator("lsq", LeastSquaresEstimator, ((), {**_DITHER, "extremum_seeker.gain": 0.03}))
register_estimator("secant", SecantEstimator, (("fast.yaml",), {}))
register_estimator("edge", EdgeEstimator, (("robust.yaml",), {}))

from . import extensions as _extensions  # noqa: E402  (its modules import this one)

_extensions.load()
