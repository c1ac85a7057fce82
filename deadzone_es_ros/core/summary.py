"""The run summary shared by ``simulate``, ``run`` and ``summarize`` (same keys, same maths)."""

from __future__ import annotations

import math

import numpy as np

SUMMARY_KEYS = ("delta_hat_final", "theta_amplitude_initial", "cost_initial", "cost_final",
                "convergence_time_s", "steps", "wall_time_s")


def convergence_index(delta_hat: np.ndarray, start: int, tolerance: float = 0.05) -> int | None:
    """First index ≥ start from which δ̂ stays within ``tolerance`` (relative) of its final value."""
    if start < 0 or start >= len(delta_hat):
        return None
    final = delta_hat[-1]
    band = tolerance * abs(final) if final != 0 else tolerance
    outside = np.flatnonzero(np.abs(delta_hat[start:] - final) > band)
    return start if outside.size == 0 else start + int(outside[-1]) + 1


def summarize_series(theta, delta_hat, cost, sample_time: float, cost_window: int, es_start_step: int,
                     wall_time_s: float | None) -> dict:
    """Summary of one run from its sampled θ, δ̂ and J (index k = time k·Ts).

    * ``theta_amplitude_initial`` — peak |θ| over the last N samples before the ES starts
      (before the end of the run when it never starts); ``cost_initial`` — J at that moment.
    * ``convergence_time_s`` — time after ES start until δ̂ stays within 5 % of its final
      value; ``None`` when the ES never starts within the run.
    """
    theta, delta_hat, cost = (np.asarray(a, dtype=float) for a in (theta, delta_hat, cost))
    steps = len(theta)
    if steps == 0:
        raise ValueError("empty run: no samples to summarise")
    started = 0 <= es_start_step < steps
    end = es_start_step if started else steps
    end = max(end, 1)
    window = theta[max(0, end - cost_window):end]
    conv = convergence_index(delta_hat, es_start_step) if started else None
    return {
        "delta_hat_final": float(delta_hat[-1]),
        "theta_amplitude_initial": float(np.max(np.abs(window))),
        "cost_initial": float(cost[end - 1]),
        "cost_final": float(cost[-1]),
        "convergence_time_s": None if conv is None else float((conv - es_start_step) * sample_time),
        "steps": int(steps),
        "wall_time_s": None if wall_time_s is None else float(wall_time_s),
    }


def run_summary(signals, config, wall_time_s: float | None, stopped_reason: str | None = None,
                **extra) -> dict:
    """The summary every verb prints (``simulate``, ``run``, ``summarize``): the keys of
    :func:`summarize_series` for a run's ``signals`` (``theta``, ``delta_hat``, ``cost``, one
    value per step) under ``config`` (an ExperimentConfig), plus ``model`` and
    ``stopped_reason`` and ``extra``; non-finite numbers become None (JSON has no NaN)."""
    steps = min(len(signals[name]) for name in ("theta", "delta_hat", "cost"))
    summary = summarize_series(signals["theta"][:steps], signals["delta_hat"][:steps], signals["cost"][:steps],
                               config.sample_time, config.seeker.cost_window, config.seeker.start_step,
                               wall_time_s)
    summary.update(model=config.plant.model, stopped_reason=stopped_reason, **extra)
    return {key: finite_or_none(value) for key, value in summary.items()}


def finite_or_none(value):
    """JSON has no NaN: map non-finite floats to None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def percentiles(samples, qs=(50, 99)) -> dict:
    """``{"p50": …, "p99": …}`` of ``samples`` (None each when there are none)."""
    if len(samples) == 0:
        return {f"p{q}": None for q in qs}
    arr = np.asarray(samples, dtype=float)
    return {f"p{q}": float(np.percentile(arr, q)) for q in qs}


class Histogram:
    """Fixed-memory distribution of a long-running measurement (e.g. a control latency over hours):
    ``bins`` bins of ``width`` from 0, the last one open; percentiles to within one bin."""

    def __init__(self, width: float, bins: int):
        self.width = width
        self.counts = np.zeros(bins, dtype=np.int64)
        self.n = 0
        self.maximum = 0.0               # exact, not binned

    def add(self, value: float) -> None:
        self.counts[min(int(value / self.width), self.counts.size - 1) if value > 0 else 0] += 1
        self.n += 1
        if value > self.maximum:
            self.maximum = value

    def __len__(self) -> int:
        return self.n

    def distribution(self, qs=(50, 90, 99, 99.9)) -> dict:
        """A report's form: ``{"p50": …, …, "max": …, "n": …}`` (max None when empty)."""
        return {**self.percentiles(qs), "max": self.maximum if self.n else None, "n": self.n}

    def sparse(self) -> dict:
        """``{"width_us": width, "bins": {index: count}}`` of the non-empty bins (a report's form)."""
        nonzero = np.flatnonzero(self.counts)
        return {"width_us": self.width, "bins": {str(int(i)): int(self.counts[i]) for i in nonzero}}

    def percentiles(self, qs=(50, 99)) -> dict:
        """``{"p50": …}``: the upper edge of the bin holding each percentile (None when empty)."""
        total = len(self)
        if total == 0:
            return {f"p{q}": None for q in qs}
        cumulative = np.cumsum(self.counts)
        return {f"p{q}": float((np.searchsorted(cumulative, q / 100 * total) + 1) * self.width) for q in qs}


def span_rate(count: int, first: float, last: float) -> float | None:
    """Messages per second over a span: (count − 1) / (last − first); None for < 2 or no span."""
    return (count - 1) / (last - first) if count >= 2 and last > first else None


def period_stats(times) -> dict | None:
    """Period statistics of arrival ``times`` [s]: mean rate [Hz] (= :func:`span_rate`), min/max/std
    of the period [s] and how many periods; None for fewer than 2 samples."""
    t = np.asarray(times, dtype=float)
    if t.size < 2:
        return None
    periods = np.diff(t)
    rate = span_rate(int(t.size), float(t[0]), float(t[-1]))
    return {"rate": math.inf if rate is None else rate, "min": float(periods.min()),
            "max": float(periods.max()), "std": float(periods.std()), "window": int(periods.size)}
