"""Offline closed-loop simulator: plant → dead-zone → LQG → D̂_δ → extremum seeker.

It steps exactly the objects the nodes wrap (:class:`WheelPlant`, :class:`LqgController`,
:class:`ExtremumSeeker`) in the order the lockstep graph does, so a lockstep run of the
graph reproduces these sequences bit for bit. :func:`simulate_batch` runs many
configurations at once (rows of the same arrays) for parameter studies.

Order of one step k::

    u(k)          = controller.command(δ(k))            # D̂_δ(−K x̂(k|k−1) + r¹(k)), r¹ = excitation
    u_a(k), y(k), θ(k) = plant.step(u(k))               # x → x(k+1)
    controller.update(y(k), u(k), u_a(k))              # x̂ → x̂(k+1|k)
    δ(k+1), δ̂(k+1), J(k), ξ(k) = seeker.step(θ(k))
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from .config import ExperimentConfig
from .errors import ConfigError
from .extremum_seeker import ExtremumSeeker
from .lqg import LqgController
from .loop import build_controller, build_plant, build_seeker
from .plant import WheelPlant
from .topology import SERIES_TOPICS

#: Signals recorded per step: every series of the topology table plus the applied input.
SIGNALS = tuple(SERIES_TOPICS) + ("u_applied",)
#: Also recorded: the measured outputs y(k) (what /measurement carries besides u_applied),
#: shape (batch, steps, p) — the identification data with ``u_applied`` and ``excitation``.
OUTPUTS = "y"


@dataclass
class SimulationResult:
    """Time series of one or many runs; arrays have shape (steps,) or (batch, steps)."""

    config: ExperimentConfig
    time: np.ndarray
    signals: dict[str, np.ndarray]
    steps: int
    wall_time_s: float
    stopped_reason: str | None = None
    extra: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]


def build_loop(config: ExperimentConfig, batch: int = 1, gain=None, amplitude=None,
               delta_hat_initial=None, true_dead_zone=None):
    """The three step objects for one configuration (batched rows)."""
    return (build_plant(config, batch, true_dead_zone), build_controller(config, batch),
            build_seeker(config, batch, gain, amplitude, delta_hat_initial))


def check_memory(steps: int, batch: int, outputs: int) -> None:
    """Refuse, with one line, a run whose recorded series would not fit in half of this
    machine's memory (``--t-end 1e7`` would ask for tens of GB)."""
    need = steps * batch * (len(SIGNALS) + outputs) * 8
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return
    if need > total / 2:
        raise ConfigError(f"parameter 'simulation.t_end': {steps} steps x {batch} runs need "
                          f"{need / 2**30:.1f} GiB for their series, more than half of this machine's "
                          f"{total / 2**30:.0f} GiB; shorten the run")


def run_loop(plant: WheelPlant, controller: LqgController, seeker: ExtremumSeeker, steps: int,
             tilt_limit: float = np.inf):
    """Step the loop ``steps`` times; returns (signals, steps_done, stopped_reason)."""
    batch = seeker.batch
    check_memory(steps, batch, plant.model.C.shape[0])
    out = {name: np.zeros((batch, steps)) for name in SIGNALS}
    out[OUTPUTS] = y_o = np.zeros((batch, steps, plant.model.C.shape[0]))
    theta_o, u_o, ua_o, r_o = out["theta"], out["u"], out["u_applied"], out["excitation"]
    d_o, dh_o, j_o, g_o = out["delta"], out["delta_hat"], out["cost"], out["gradient"]
    current = controller.estimator_form == "current"
    reason = None
    k = 0
    for k in range(steps):
        delta = seeker.delta
        if current:
            u = controller.command(delta, plant.measure())   # current form: D = 0, y(k) before u(k)
        else:
            u = controller.command(delta)
        u_applied, y, theta = plant.step(u)
        controller.update(y, u, u_applied)
        result = seeker.step(theta)
        theta_o[:, k] = theta
        u_o[:, k] = u
        ua_o[:, k] = u_applied
        r_o[:, k] = controller.last_excitation
        y_o[:, k] = y
        d_o[:, k] = delta
        dh_o[:, k] = result.delta_hat
        j_o[:, k] = result.cost
        g_o[:, k] = result.gradient
        if not np.abs(theta).max() <= tilt_limit:  # also true for NaN
            reason = f"|theta| exceeded the tilt limit {tilt_limit:g} rad at step {k}"
            k += 1
            return {name: arr[:, :k] for name, arr in out.items()}, k, reason
    return out, steps, reason


def simulate(config: ExperimentConfig) -> SimulationResult:
    """One deterministic run of ``config.steps`` samples."""
    plant, controller, seeker = build_loop(config)
    start = time.perf_counter()
    signals, steps, reason = run_loop(plant, controller, seeker, config.steps, config.plant.tilt_limit)
    wall = time.perf_counter() - start
    signals = {name: arr[0] for name, arr in signals.items()}
    return SimulationResult(config, np.arange(steps) * config.sample_time, signals, steps, wall, reason)


def simulate_batch(config: ExperimentConfig, gain=None, amplitude=None, delta_hat_initial=None,
                   true_dead_zone=None) -> SimulationResult:
    """Many runs at once: each of the given 1-D arrays sets one parameter per row.

    Arrays broadcast against each other; windows (N, L, φ), model and ES start are shared.
    Rows that exceed the tilt limit keep running (the batch is not stopped); check
    ``np.abs(result['theta']).max(axis=1)``.
    """
    arrays = [np.atleast_1d(np.asarray(a, float)) for a in (gain, amplitude, delta_hat_initial, true_dead_zone)
              if a is not None]
    batch = int(np.broadcast_shapes(*(a.shape for a in arrays))[0]) if arrays else 1

    def rows(value):
        return None if value is None else np.broadcast_to(np.asarray(value, float), (batch,))

    plant, controller, seeker = build_loop(config, batch, rows(gain), rows(amplitude),
                                                 rows(delta_hat_initial), rows(true_dead_zone))
    start = time.perf_counter()
    signals, steps, reason = run_loop(plant, controller, seeker, config.steps)
    wall = time.perf_counter() - start
    return SimulationResult(config, np.arange(steps) * config.sample_time, signals, steps, wall, reason)


def static_cost_map(config: ExperimentConfig, delta_hats, t_end: float = 100.0, settle_fraction: float = 0.5):
    """J(δ̂) for fixed δ̂ (ES never starts): mean J over the last part of each run."""
    fixed = config.with_overrides(**{"extremum_seeker.start_time": -1.0, "simulation.t_end": t_end})
    delta_hats = np.asarray(delta_hats, float)
    result = simulate_batch(fixed, delta_hat_initial=delta_hats)
    tail = int(result.steps * settle_fraction)
    return result["cost"][:, tail:].mean(axis=1)


__all__ = ["SIGNALS", "OUTPUTS", "SimulationResult", "build_loop", "run_loop", "simulate", "simulate_batch",
           "static_cost_map"]
