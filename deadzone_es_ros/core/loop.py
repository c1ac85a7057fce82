"""The loop's step objects built from an :class:`~.config.ExperimentConfig`.

The offline simulator and the three nodes call these same builders, so they step identical
objects: the plant on ``plant.model``, the LQG designed on ``controller.design_model`` (the
plant's model unless another is given, e.g. one identified from a recording), the seeker.
"""

from __future__ import annotations

from .config import ExperimentConfig
from .errors import ConfigError
from .excitation import build_excitation
from .extremum_seeker import ExtremumSeeker
from .lqg import LqgController, LqgDesign, design_lqg
from .models import WheelModel, build_model
from .plant import WheelPlant


def plant_model(config: ExperimentConfig) -> WheelModel:
    return build_model(config.parameters, config.plant.model)


def design_model(config: ExperimentConfig) -> WheelModel:
    return build_model(config.parameters, config.controller.design_model)


def build_plant(config: ExperimentConfig, batch: int = 1, true_dead_zone=None) -> WheelPlant:
    """The plant x(k+1) = A x + B D_δ(u) of ``plant.model`` (Fig 2.5), or the nonlinear twin
    (A.1–A.2 by RK4, :class:`.twin.NonlinearWheelPlant`) for ``plant.model: nonlinear``."""
    p = config.plant
    if p.model == "nonlinear":
        from .twin import NonlinearWheelPlant

        return NonlinearWheelPlant(config.parameters, p.true_dead_zone if true_dead_zone is None else true_dead_zone,
                                   batch)
    return WheelPlant(plant_model(config), p.true_dead_zone if true_dead_zone is None else true_dead_zone,
                      batch, p.process_noise_std, p.measurement_noise_std, p.seed, p.actuator_limit,
                      p.dead_zone_schedule, config.sample_time)


def build_design(config: ExperimentConfig) -> LqgDesign:
    """The LQG gains designed on ``controller.design_model`` (§4.3)."""
    c = config.controller
    return design_lqg(design_model(config), c.state_weight, c.input_weight, c.process_noise_cov,
                      c.measurement_noise_cov)


def build_controller(config: ExperimentConfig, batch: int = 1) -> LqgController:
    """LQG + dead-zone inverse D̂_δ (Fig 2.6) with the identification excitation r¹ of the
    ``excitation.*`` parameters (none by default); a design that cannot run is a ConfigError."""
    c = config.controller
    excitation = build_excitation(config.parameters)
    try:
        return LqgController(build_design(config), c.estimator_form, c.kalman_input, batch, excitation)
    except ValueError as exc:
        raise ConfigError(f"parameter 'controller.estimator_form': {exc}") from None


def build_seeker(config: ExperimentConfig, batch: int = 1, gain=None, amplitude=None,
                 delta_hat_initial=None) -> ExtremumSeeker:
    return ExtremumSeeker(config.seeker, batch, gain, amplitude, delta_hat_initial)


__all__ = ["plant_model", "design_model", "build_plant", "build_design", "build_controller", "build_seeker"]
