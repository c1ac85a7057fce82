"""The typed experiment configuration, built once from a flat parameter map.

:func:`build_config` checks a ``{dotted name: value}`` map against the parameter table
(:mod:`.parameters`: defaults filled in, old names renamed, unknown names refused) and returns
an :class:`ExperimentConfig` with one typed section per part of the loop. The offline tools
build it from parameter files, the nodes from their declared ROS parameters; both then make
their step objects with :mod:`.loop`, so a node and the offline simulator cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from .dead_zone_schedule import DeadZoneSchedule, parse_schedule
from .errors import ConfigError
from .parameters import check_parameters


@dataclass(frozen=True)
class PlantConfig:
    """The plant: which model, the true dead-zone, noise and the tilt stop."""

    model: str
    true_dead_zone: float
    tilt_limit: float
    process_noise_std: float
    measurement_noise_std: float
    seed: int
    actuator_limit: float = float("inf")
    dead_zone_schedule: "DeadZoneSchedule | None" = None   # drift of the true δ; None = constant


@dataclass(frozen=True)
class ControllerConfig:
    """The discrete LQG and what it is designed on (§4.3, Appendix D)."""

    design_model: str                 # resolved: the plant's model when the parameter is empty
    state_weight: float
    input_weight: float
    process_noise_cov: float
    measurement_noise_cov: float
    estimator_form: str
    kalman_input: str


@dataclass(frozen=True)
class ExtremumSeekerConfig:
    """Settings of the discrete extremum seeker (§3.1, §4.4.2)."""

    estimator: str
    amplitude: float
    period: int
    gain: float
    phase: int
    cost_window: int
    start_step: int          # first step with dither and integrator on; -1 = never
    delta_hat_initial: float
    delta_hat_min: float
    delta_hat_max: float
    mopp_fill: str
    stale_periods: int
    sample_time: float
    # -- estimators beyond the thesis (core/estimators.py); defaults = the parameter table's --
    auto_tune: bool = False           # true: limit-cycle period and J(δ̂0) measured from θ before ES start
    auto_window: int = 1000           # samples of θ before the start the auto-tuning looks at
    highpass_ratio: float = 0.5       # hpf: high-pass cutoff / dither frequency
    lowpass_ratio: float = 0.5        # hpf, newton: low-pass cutoff / dither frequency
    riccati_rate: float = 0.5         # newton: Riccati filter rate / dither frequency
    gamma_max: float = 100.0          # newton: bound on the inverse-Hessian estimate
    lsq_window: int = 0               # lsq: regression window [samples]; 0 = L
    hold_period: int = 0              # secant: hold period P [samples]; 0 = N (or measured: auto_tune)
    hold_settle: float = 0.5          # secant: settling part of a hold [periods P]
    hold_measure: int = 1             # secant: measuring part of a hold [whole periods P]
    hold_tolerance: float = 0.0       # secant: > 0: measure blocks until two agree this closely
    hold_max: int = 8                 # secant: at most this many measuring blocks per hold
    probe_step: float = 0.5           # secant: first probe δ̂0 + h
    step_limit: float = 2.0           # secant: largest move of δ̂ per hold
    significance: float = 0.01        # edge: one-sided level of a significant J difference
    edge_margin: float = 0.04         # edge: δ̂ settles this far above the edge
    watch_holds: int = 3              # edge: quiet holds before a re-measurement below the edge
    edge_slope: float = 0.025         # edge: prior steep-side slope dJ/dδ (model knowledge); 0 = learn it
    edge_drift_max: float = 0.0       # edge: largest drift rate of the edge tracked [per s]; 0 = none
    theta_limit: float = float("inf")  # |θ| beyond this is implausible: rejected like a non-finite sample
    #: every ``extremum_seeker.*`` value by its short name, the fields above included: an
    #: estimator of core/extensions reads its own registered parameters here
    parameters: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False, hash=False)

    @property
    def stale_after_s(self) -> float:
        """θ silent longer than this freezes adaptation."""
        return self.stale_periods * self.sample_time


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment: the full flat parameter map plus the typed sections."""

    parameters: Mapping[str, Any] = field(repr=False)
    sample_time: float
    mode: str
    plant: PlantConfig
    controller: ControllerConfig
    seeker: ExtremumSeekerConfig
    t_end: float

    @property
    def steps(self) -> int:
        """Samples in a run: round(t_end / Ts)."""
        return steps_for(self.t_end, self.sample_time)

    def with_overrides(self, **values: Any) -> "ExperimentConfig":
        """Re-validate with some parameters replaced (None values are ignored)."""
        params = dict(self.parameters)
        params.update({k: v for k, v in values.items() if v is not None})
        return build_config(params)


def steps_for(duration_s: float, sample_time: float) -> int:
    """Samples in ``duration_s``: round(duration / Ts)."""
    return int(round(duration_s / sample_time))


def build_config(params: Mapping[str, Any]) -> ExperimentConfig:
    """Validate a flat parameter map (missing names take their defaults) and build the
    :class:`ExperimentConfig`. Raises :class:`ConfigError` naming the parameter at fault."""
    v = check_parameters(params)
    plant = PlantConfig(model=v["plant.model"], true_dead_zone=v["true_dead_zone"], tilt_limit=v["tilt_limit"],
                        process_noise_std=v["process_noise_std"],
                        measurement_noise_std=v["measurement_noise_std"], seed=v["seed"],
                        actuator_limit=v["actuator_limit"],
                        dead_zone_schedule=parse_schedule(v["plant.dead_zone_schedule"]))
    controller = ControllerConfig(
        design_model=v["controller.design_model"] or v["plant.model"],
        state_weight=v["controller.state_weight"], input_weight=v["controller.input_weight"],
        process_noise_cov=v["controller.process_noise_cov"],
        measurement_noise_cov=v["controller.measurement_noise_cov"],
        estimator_form=v["controller.estimator_form"], kalman_input=v["controller.kalman_input"])
    from .twin import check_twin

    check_twin(v)          # the nonlinear twin's settings (its non-idealities need plant.model: nonlinear)
    if steps_for(v["simulation.t_end"], v["sample_time"]) < 1:
        raise ConfigError(f"parameter 'simulation.t_end': {v['simulation.t_end']:g} s is shorter than one "
                          f"sample (Ts = {v['sample_time']:g} s)")
    if v["plant.late_recover_fraction"] >= v["plant.late_warn_fraction"]:
        raise ConfigError(f"parameter 'plant.late_recover_fraction': {v['plant.late_recover_fraction']:g} must be "
                          f"below plant.late_warn_fraction {v['plant.late_warn_fraction']:g}")
    return ExperimentConfig(parameters=v, sample_time=v["sample_time"], mode=v["mode"], plant=plant,
                            controller=controller, seeker=_seeker_config(v), t_end=v["simulation.t_end"])


def _seeker_config(v: Mapping[str, Any]) -> ExtremumSeekerConfig:
    period, window = v["extremum_seeker.period"], v["extremum_seeker.cost_window"]
    if period <= window:
        raise ConfigError(
            f"parameter 'extremum_seeker.period': L = {period} must exceed the cost window N = {window} (§3.2)")
    low, high = v["extremum_seeker.delta_hat_min"], v["extremum_seeker.delta_hat_max"]
    if low >= high:
        raise ConfigError(f"parameter 'extremum_seeker.delta_hat_min': {low} must be below delta_hat_max {high}")
    start_time = v["extremum_seeker.start_time"]
    start_step = -1 if start_time < 0 else steps_for(start_time, v["sample_time"])
    initial = v["extremum_seeker.delta_hat_initial"]
    if not low <= initial <= high:
        raise ConfigError(f"parameter 'extremum_seeker.delta_hat_initial': {initial} lies outside the "
                          f"anti-windup bounds [{low}, {high}] (extremum_seeker.delta_hat_min/max)")
    return ExtremumSeekerConfig(
        estimator=v["extremum_seeker.estimator"], amplitude=v["extremum_seeker.amplitude"], period=period,
        gain=v["extremum_seeker.gain"], phase=v["extremum_seeker.phase"], cost_window=window,
        start_step=start_step, delta_hat_initial=initial, delta_hat_min=low, delta_hat_max=high,
        mopp_fill=v["extremum_seeker.mopp_fill"], stale_periods=v["extremum_seeker.stale_periods"],
        theta_limit=v["extremum_seeker.theta_limit"],
        sample_time=v["sample_time"],
        auto_tune=v["extremum_seeker.auto_tune"],
        auto_window=steps_for(v["extremum_seeker.auto_window"], v["sample_time"]),
        highpass_ratio=v["extremum_seeker.highpass_ratio"], lowpass_ratio=v["extremum_seeker.lowpass_ratio"],
        riccati_rate=v["extremum_seeker.riccati_rate"], gamma_max=v["extremum_seeker.gamma_max"],
        lsq_window=v["extremum_seeker.lsq_window"], hold_period=v["extremum_seeker.hold_period"],
        hold_settle=v["extremum_seeker.hold_settle"], hold_measure=v["extremum_seeker.hold_measure"],
        hold_tolerance=v["extremum_seeker.hold_tolerance"], hold_max=v["extremum_seeker.hold_max"],
        probe_step=v["extremum_seeker.probe_step"], step_limit=v["extremum_seeker.step_limit"],
        significance=v["extremum_seeker.significance"], edge_margin=v["extremum_seeker.edge_margin"],
        watch_holds=v["extremum_seeker.watch_holds"], edge_slope=v["extremum_seeker.edge_slope"],
        edge_drift_max=v["extremum_seeker.edge_drift_max"],
        parameters={name.split(".", 1)[1]: value for name, value in v.items()
                    if name.startswith("extremum_seeker.")})


__all__ = ["ConfigError", "PlantConfig", "ControllerConfig", "ExtremumSeekerConfig", "ExperimentConfig",
           "build_config", "steps_for"]
