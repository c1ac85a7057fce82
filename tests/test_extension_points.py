"""The extension points of the core: model registry, gradient-estimator registry, and the
seeker's stale-θ policy, all usable offline exactly as the nodes use them."""

import numpy as np
import pytest

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.estimators import (BENCH_PRESETS, ESTIMATORS, MoppEstimator, register_estimator,
                                             unregister_estimator)
from deadzone_es_ros.core.loop import build_controller, build_seeker, design_model, plant_model
from deadzone_es_ros.core.models import MODELS, WheelModel, register_model
from deadzone_es_ros.core.parameters import SPECS, check_value
from deadzone_es_ros.core.simulation import simulate


def test_the_registries_hold_both_wheel_models_and_the_mopp_estimator():
    assert set(MODELS) >= {"physical", "clmoesp"}
    assert ESTIMATORS["mopp"] is MoppEstimator
    assert build_config({}).seeker.estimator == "mopp"


def test_a_registered_model_becomes_a_valid_plant_and_design_model():
    physical = MODELS["physical"].build

    def scaled(params):
        model = physical(params)
        return WheelModel("scaled", model.system, model.theta_state, model.output_names, model.initial_state)

    register_model("scaled_test_model", scaled, "the physical model under another name (test)")
    try:
        check_value(SPECS["plant.model"], "scaled_test_model")
        config = build_config({"controller.design_model": "scaled_test_model"})
        assert design_model(config).name == "scaled" and plant_model(config).name == "physical"
    finally:
        del MODELS["scaled_test_model"]
    with pytest.raises(ConfigError, match="plant.model"):
        build_config({"plant.model": "scaled_test_model"})


def test_the_controller_is_designed_on_design_model_not_on_the_plant_model():
    same = build_controller(build_config({}))
    other = build_controller(build_config({"controller.design_model": "clmoesp"}))
    assert same.design.K.shape == (4,) and other.design.K.shape == (5,)


class _HalfMopp(MoppEstimator):
    """A registered estimator: MOPP's estimate, halved (the seeker must use whatever it returns)."""

    def estimate(self, k, cost, delta, active):
        return 0.5 * super().estimate(k, cost, delta, active)


def test_a_registered_estimator_is_selected_by_its_parameter_and_drives_the_integrator():
    before = (dict(ESTIMATORS), dict(BENCH_PRESETS))
    register_estimator("half_mopp_test", _HalfMopp)
    try:
        base = {"simulation.t_end": 30.0, "extremum_seeker.start_time": 10.0,
                "extremum_seeker.delta_hat_initial": 1.0}
        mopp = simulate(build_config(base))
        half = simulate(build_config({**base, "extremum_seeker.estimator": "half_mopp_test",
                                      "extremum_seeker.gain": 6.0}))
    finally:
        unregister_estimator("half_mopp_test")
    assert (ESTIMATORS, BENCH_PRESETS) == before          # nothing of the test left registered
    # K/2-halved gradient with 2K gain: the same integrator increments, to rounding.
    np.testing.assert_allclose(half["delta_hat"], mopp["delta_hat"], rtol=0, atol=1e-12)
    assert not np.allclose(mopp["delta_hat"], 1.0)


def _seeker(**overrides):
    config = build_config({"extremum_seeker.start_time": 0.0, "extremum_seeker.period": 40,
                           "extremum_seeker.cost_window": 8, "extremum_seeker.phase": 3,
                           "extremum_seeker.stale_periods": 5, **overrides})
    return build_seeker(config)


def test_theta_silent_past_stale_periods_freezes_adaptation_until_n_fresh_samples():
    seeker = _seeker()
    rng = np.random.default_rng(1)
    for _ in range(30):
        seeker.step(np.array([rng.normal()]))
    assert not seeker.theta_silent(0.05)              # exactly stale_periods x Ts: not yet
    assert seeker.theta_silent(0.051)
    assert not seeker.theta_silent(1.0)               # already frozen: reported once
    held = seeker.delta_hat.copy()
    for _ in range(8):                                # N = 8 fresh samples refill the cost window
        seeker.step(np.array([rng.normal()]))
        np.testing.assert_array_equal(seeker.delta_hat, held)
    seeker.step(np.array([rng.normal()]))
    assert not np.array_equal(seeker.delta_hat, held) and seeker.refill == 0


def test_a_stale_gap_keeps_the_dither_phase_and_the_estimator_window():
    frozen, free = _seeker(), _seeker()
    thetas = np.sin(np.arange(60) * 0.3)
    for theta in thetas[:30]:
        frozen.step(np.array([theta]))
        free.step(np.array([theta]))
    frozen.theta_silent(1.0)
    for theta in thetas[30:]:
        a, b = frozen.step(np.array([theta])), free.step(np.array([theta]))
        np.testing.assert_array_equal(a.gradient, b.gradient)     # ξ and J are unaffected
        np.testing.assert_array_equal(a.cost, b.cost)
    assert frozen.k == free.k
