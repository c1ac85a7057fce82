"""Offline closed-loop simulator: plant → dead-zone → LQG → D̂_δ → extremum seeker.

It steps the objects the nodes wrap (:class:`WheelPlant`, :class:`LqgController`,
:class:`ExtremumSeeker`) in the order the lockstep graph does (:func:`run_loop`, the *object
path*), or — when the configuration allows it — the compiled scalar kernels of
:mod:`.kernels` (:func:`run_compiled`, the *compiled path*), which perform the objects' float
operations in the same order; either way a lockstep run of the graph reproduces these
sequences bit for bit. :func:`simulate_batch` runs many configurations at once (rows of the
same arrays) for parameter studies. ``SimulationResult.extra["path"]`` says which path ran.

The nonlinear twin (``plant.model: nonlinear``, :mod:`.twin`) has its own fused loop
(:func:`.twin.run_rows_twin`, the same controller and seeker kernels), noise included.

The compiled path covers the thesis loop: the ``mopp`` estimator (both ``mopp_fill``
policies), both estimator forms and Kalman inputs, any actuator limit, any excitation r¹
(precomputed from ``Excitation.value(k)``), any dead-zone schedule (Δδ(k) precomputed from
the plant's schedule), without noise. Everything else (the other
estimators, process or measurement noise, numba not installed) runs on the object path.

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
from .estimators import MoppEstimator
from .extremum_seeker import ExtremumSeeker
from .lqg import KALMAN_INPUTS, LqgController
from .loop import build_controller, build_plant, build_seeker
from .plant import WheelPlant
from .seeker_runtime import seeker_series
from .topology import SERIES_TOPICS

#: Signals recorded per step: every series of the topology table plus the applied input.
SIGNALS = tuple(SERIES_TOPICS) + ("u_applied",)
#: The seeker's series recorded from its step's output, by name (:func:`.seeker_runtime.seeker_series`:
#: a series topic without a SeekerOutput field is refused here, at import, by name). δ is the
#: loop's own: δ(k), the input of step k, is recorded before the step.
SEEKER_SIGNALS = tuple(name for name in seeker_series() if name != "delta")
#: The signals the loop records itself (the rest of SIGNALS are the seeker's).
LOOP_SIGNALS = ("theta", "u", "u_applied", "excitation", "delta")
_UNRECORDED = set(SIGNALS) - set(LOOP_SIGNALS) - set(SEEKER_SIGNALS)
if _UNRECORDED:
    raise ValueError(f"series {', '.join(sorted(_UNRECORDED))} of the topology table are published by a node "
                     "the offline simulator does not step (core/simulation.py records the loop's and the "
                     "seeker's series only)")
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
    theta_o, u_o, ua_o, r_o, d_o = (out[name] for name in LOOP_SIGNALS)
    seeker_o = [(name, out[name]) for name in SEEKER_SIGNALS]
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
        for name, series in seeker_o:          # δ̂(k+1), J(k), ξ(k), … by name
            series[:, k] = getattr(result, name)
        if not np.abs(theta).max() <= tilt_limit:  # also true for NaN
            reason = f"|theta| exceeded the tilt limit {tilt_limit:g} rad at step {k}"
            k += 1
            return {name: arr[:, :k] for name, arr in out.items()}, k, reason
    return out, steps, reason


def compiled_unsupported(plant: WheelPlant, controller: LqgController, seeker: ExtremumSeeker) -> str | None:
    """Why these step objects cannot run on the compiled path (None: they can)."""
    from . import kernels

    if not kernels.COMPILED:
        return "numba is not available"
    missing = [name for name in SIGNALS if name not in kernels.SERIES]
    if missing:
        return (f"series {', '.join(missing)}, which the compiled kernels do not compute "
                "(core/kernels.py SERIES; the step objects do)")
    from .twin import NonlinearWheelPlant

    if type(plant) not in (WheelPlant, NonlinearWheelPlant) or type(controller) is not LqgController \
            or type(seeker) is not ExtremumSeeker:
        return "step objects of other classes"
    if type(seeker.estimator) is not MoppEstimator:
        return f"the {seeker.config.estimator!r} gradient estimator"
    if plant.process_noise_std or plant.measurement_noise_std:
        return "process or measurement noise"
    if not seeker.enabled or seeker.refill or seeker._perturbation is not None or seeker._observe is not None:
        return "a seeker state the kernels do not model"
    if controller.design.C.shape[0] != plant.model.C.shape[0]:
        return "controller and plant with different outputs"
    return None


# The kernels' arguments are always fresh, writable, C-contiguous float64 copies, so numba
# compiles (or loads) exactly one specialisation (a read-only or strided view would be another).
def _rows(value, batch: int) -> np.ndarray:
    return np.array(np.broadcast_to(np.asarray(value, dtype=float), (batch,)), dtype=float, order="C")


def _matrix(value) -> np.ndarray:
    return np.array(value, dtype=float, order="C")


def run_compiled(plant: WheelPlant, controller: LqgController, seeker: ExtremumSeeker, steps: int,
                 tilt_limit: float = np.inf):
    """:func:`run_loop` on the compiled kernels (:func:`.kernels.run_rows`), from the objects'
    current state: same signals, same bits, same stop. The objects themselves are not advanced.
    Only for objects :func:`compiled_unsupported` accepts."""
    from . import kernels

    batch = seeker.batch
    p = plant.model.C.shape[0]
    check_memory(steps, batch, p)
    out = {name: np.zeros((batch, steps)) for name in SIGNALS}
    out[OUTPUTS] = np.zeros((batch, steps, p))
    model, design, config = plant.model, controller.design, seeker.config
    from .twin import NonlinearWheelPlant, run_rows_twin

    twin = type(plant) is NonlinearWheelPlant
    mopp = seeker.estimator
    excitation = controller.excitation
    r1 = (np.array([excitation.value(controller._k + k) for k in range(steps)], dtype=float)
          if excitation is not None else np.zeros(1))
    schedule = plant.dead_zone_schedule        # Δδ(k) from the plant's own step index on (both plants)
    dz_offset = (schedule.offsets(plant.k + np.arange(steps), plant.sample_time) if schedule is not None
                 else np.zeros(1))
    cost, window = seeker._cost, mopp._window
    seeker_f = np.ascontiguousarray(np.stack([
        _rows(cost.total, batch), _rows(window.total, batch), _rows(seeker.delta_hat, batch),
        _rows(seeker.delta, batch)], axis=1))
    seeker_i = np.tile(np.array([seeker.k, cost.index, window.index], dtype=np.int64), (batch, 1))
    if twin:       # the nonlinear twin (core/twin.py): its own fused loop, the same controller and seeker
        if plant._sensed:
            raise ValueError("run_compiled: the twin has sensed step k already (measure() before a compiled run)")
        plant_args = (_matrix(plant._P), _matrix(plant._S), _matrix(plant.x), _matrix(plant.sensor_f),
                      _matrix(plant.delay_buffer), np.array(plant.sensor_i, dtype=np.int64, order="C"),
                      _rows(plant.dead_zone_positive, batch), _rows(plant.dead_zone_negative, batch),
                      _matrix(dz_offset), schedule is not None, plant.compiled_noise(steps), plant.has_noise)
        fused = run_rows_twin
    else:
        plant_args = (_matrix(model.A), _matrix(model.B), _matrix(model.C), _matrix(model.D),
                      bool(model.has_feedthrough), int(model.theta_state), _rows(plant.true_dead_zone, batch),
                      _matrix(dz_offset), schedule is not None, float(plant.actuator_limit), _matrix(plant.x))
        fused = kernels.run_rows
    series = [out[name] for name in kernels.SERIES]
    done, stop = fused(
        *plant_args,
        _matrix(design.A), _matrix(design.B), _matrix(design.C), _matrix(design.D), controller._D is not None,
        _matrix(design.K), _matrix(design.L), _matrix(design.M), controller.estimator_form == "current",
        KALMAN_INPUTS.index(controller.kalman_input), _matrix(controller.x_hat), r1, excitation is not None,
        _matrix(mopp.dither._cosine), _rows(seeker.amplitude, batch), _rows(seeker.gain, batch), int(config.phase),
        int(config.start_step), float(config.delta_hat_min), float(config.delta_hat_max),
        config.mopp_fill == "continuous",
        _matrix(cost.buffer), _matrix(window.buffer), seeker_f, seeker_i,
        int(steps), float(tilt_limit), out[OUTPUTS], *series)
    if stop >= 0:
        reason = f"|theta| exceeded the tilt limit {tilt_limit:g} rad at step {stop}"
        return {name: arr[:, :done] for name, arr in out.items()}, done, reason
    return out, steps, None


def _run(plant, controller, seeker, steps: int, tilt_limit: float, path: str):
    """Run on the requested path ("auto": compiled when supported); returns
    (signals, steps done, stop reason, extra)."""
    if path not in ("auto", "compiled", "objects"):
        raise ValueError(f"path must be 'auto', 'compiled' or 'objects', not {path!r}")
    why = compiled_unsupported(plant, controller, seeker) if path != "objects" else "requested"
    if why is None:
        return (*run_compiled(plant, controller, seeker, steps, tilt_limit), {"path": "compiled"})
    if path == "compiled":
        raise ConfigError(f"the compiled simulator cannot run this configuration: {why}")
    return (*run_loop(plant, controller, seeker, steps, tilt_limit), {"path": "objects", "objects_reason": why})


def simulate(config: ExperimentConfig, path: str = "auto") -> SimulationResult:
    """One deterministic run of ``config.steps`` samples.

    ``path``: "auto" (the compiled kernels when the configuration is supported, else the step
    objects), "compiled" (a ConfigError if unsupported) or "objects" (what the nodes run).
    The wall time excludes the kernels' one-off compilation (:func:`.kernels.warm_up`)."""
    plant, controller, seeker = build_loop(config)
    _warm_up(plant, controller, seeker, path)
    start = time.perf_counter()
    signals, steps, reason, extra = _run(plant, controller, seeker, config.steps, config.plant.tilt_limit, path)
    wall = time.perf_counter() - start
    signals = {name: arr[0] for name, arr in signals.items()}
    return SimulationResult(config, np.arange(steps) * config.sample_time, signals, steps, wall, reason, extra)


def _warm_up(plant, controller, seeker, path: str) -> None:
    if path != "objects" and compiled_unsupported(plant, controller, seeker) is None:
        from . import kernels
        from .twin import NonlinearWheelPlant

        kernels.warm_up()
        if type(plant) is NonlinearWheelPlant:      # its own fused loop: a 2-step run (objects not advanced)
            run_compiled(plant, controller, seeker, 2)


def simulate_batch(config: ExperimentConfig, gain=None, amplitude=None, delta_hat_initial=None,
                   true_dead_zone=None, path: str = "auto") -> SimulationResult:
    """Many runs at once: each of the given 1-D arrays sets one parameter per row.

    Arrays broadcast against each other; windows (N, L, φ), model and ES start are shared.
    Rows that exceed the tilt limit keep running (the batch is not stopped); check
    ``np.abs(result['theta']).max(axis=1)``. ``path`` as for :func:`simulate`.
    """
    arrays = [np.atleast_1d(np.asarray(a, float)) for a in (gain, amplitude, delta_hat_initial, true_dead_zone)
              if a is not None]
    batch = int(np.broadcast_shapes(*(a.shape for a in arrays))[0]) if arrays else 1

    def rows(value):
        return None if value is None else np.broadcast_to(np.asarray(value, float), (batch,))

    plant, controller, seeker = build_loop(config, batch, rows(gain), rows(amplitude),
                                                 rows(delta_hat_initial), rows(true_dead_zone))
    _warm_up(plant, controller, seeker, path)
    start = time.perf_counter()
    signals, steps, reason, extra = _run(plant, controller, seeker, config.steps, np.inf, path)
    wall = time.perf_counter() - start
    return SimulationResult(config, np.arange(steps) * config.sample_time, signals, steps, wall, reason, extra)


def static_cost_map(config: ExperimentConfig, delta_hats, t_end: float = 100.0, settle_fraction: float = 0.5):
    """J(δ̂) for fixed δ̂ (ES never starts): mean J over the last part of each run."""
    fixed = config.with_overrides(**{"extremum_seeker.start_time": -1.0, "simulation.t_end": t_end})
    delta_hats = np.asarray(delta_hats, float)
    result = simulate_batch(fixed, delta_hat_initial=delta_hats)
    tail = int(result.steps * settle_fraction)
    return result["cost"][:, tail:].mean(axis=1)


__all__ = ["SIGNALS", "SEEKER_SIGNALS", "LOOP_SIGNALS", "OUTPUTS", "SimulationResult", "build_loop", "run_loop", "run_compiled",
           "compiled_unsupported", "simulate", "simulate_batch", "static_cost_map"]
