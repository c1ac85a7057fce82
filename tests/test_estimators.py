"""Gradient estimators beyond the thesis (issue #8): synthetic cost maps, the seeker's
commands for every estimator, and config/fast.yaml in the closed loop (offline, no ROS)."""

import numpy as np
import pytest

from deadzone_es_ros.benchmarks.es import convergence_time, run_cases
from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.estimators import ESTIMATORS, secant_target
from deadzone_es_ros.core.extremum_seeker import ExtremumSeeker
from deadzone_es_ros.core.parameters import SPECS

NEW = ("hpf", "newton", "lsq", "secant")
#: per estimator: settings for a static map with no loop delay (period 60, N = 4)
SYNTHETIC = {
    "hpf": {"extremum_seeker.gain": 0.02, "extremum_seeker.amplitude": 0.2, "extremum_seeker.phase": 0},
    "newton": {"extremum_seeker.gain": 0.01, "extremum_seeker.amplitude": 0.2, "extremum_seeker.phase": 0,
               "extremum_seeker.gamma_max": 5.0},
    "lsq": {"extremum_seeker.gain": 0.02, "extremum_seeker.amplitude": 0.2, "extremum_seeker.phase": 0},
    "secant": {"extremum_seeker.gain": 1.0, "extremum_seeker.hold_period": 10, "extremum_seeker.probe_step": 0.5},
}
MAPS = {
    "quadratic": lambda d: 0.05 * (d - 2.0) ** 2,
    "v_shaped": lambda d: np.where(d < 2.0, 0.057 * (2.0 - d), 0.028 * (d - 2.0)),
    "one_sided": lambda d: np.where(d < 2.0, 0.025 * (2.0 - d), 1.1e-6 * (d - 2.0)),
}


def _seeker(estimator, batch=1, delta_hat_initial=None, **overrides):
    params = {"extremum_seeker.estimator": estimator, "extremum_seeker.start_time": 0.0,
              "extremum_seeker.period": 60, "extremum_seeker.cost_window": 4, "extremum_seeker.stale_periods": 5,
              **SYNTHETIC[estimator], **overrides}
    return ExtremumSeeker(build_config(params).seeker, batch=batch,
                          delta_hat_initial=delta_hat_initial)


def _drive(seeker, cost_map, steps):
    """θ such that the seeker's J equals cost_map(δ applied): a constant |θ| = J."""
    history = []
    for _ in range(steps):
        theta = cost_map(seeker.delta)
        history.append(seeker.step(theta).delta_hat.copy())
    return np.array(history).T


def test_the_new_estimators_are_registered_with_their_settings_in_the_parameter_table():
    assert set(ESTIMATORS) >= {"mopp", *NEW}
    assert set(SPECS["extremum_seeker.estimator"].allowed()) >= set(NEW)
    for name in ("auto_tune", "hold_tolerance", "probe_step", "lsq_window", "gamma_max", "highpass_ratio"):
        spec = SPECS[f"extremum_seeker.{name}"]
        assert spec.description and spec.nodes == ("extremum_seeker",)


@pytest.mark.parametrize("shape", tuple(MAPS))
@pytest.mark.parametrize("estimator", NEW)
def test_each_estimator_moves_toward_the_minimum_and_holds_there(estimator, shape):
    if estimator in ("hpf", "newton", "lsq") and shape == "one_sided":
        pytest.skip("a dither-based gradient of 1e-6 per unit moves delta_hat by ~1e-8 per sample: "
                    "the flat side is beyond them (README: Extremum seeking beyond the thesis)")
    starts = np.array([0.5, 3.5]) if shape != "one_sided" else np.array([0.5, 3.0])
    seeker = _seeker(estimator, batch=2, delta_hat_initial=starts)
    steps = 3000 if estimator == "secant" else 8000
    history = _drive(seeker, MAPS[shape], steps)
    final = history[:, -1]
    tol = 0.1 if estimator == "secant" else 0.25
    assert np.all(np.abs(final - 2.0) < tol), final
    assert np.all(np.abs(history[:, -steps // 5:] - 2.0) < tol + 0.05)             # and stays


def test_secant_target_finds_the_kink_of_a_v_from_either_side():
    v = MAPS["v_shaped"]
    assert secant_target([(0.0, float(v(0.0))), (0.5, float(v(0.5)))], 5.0) == pytest.approx(2.0)
    assert secant_target([(4.0, float(v(4.0))), (3.5, float(v(3.5)))], 5.0) == pytest.approx(2.0)
    assert secant_target([(4.0, float(v(4.0))), (3.5, float(v(3.5)))], 0.5) == pytest.approx(3.0)


@pytest.mark.parametrize("estimator", NEW)
def test_enable_reset_skip_and_anti_windup_behave_as_for_mopp(estimator):
    seeker = _seeker(estimator, delta_hat_initial=0.5)
    cost = MAPS["v_shaped"]
    _drive(seeker, cost, 400)
    seeker.set_enabled(False)                       # disabled: δ = δ̂, held
    held = seeker.delta_hat.copy()
    for _ in range(50):
        assert seeker.delta[0] == seeker.delta_hat[0]
        seeker.step(cost(seeker.delta))
    np.testing.assert_array_equal(seeker.delta_hat, held)
    seeker.set_enabled(True)
    k = seeker.k
    seeker.skip()                                   # a missing θ: δ̂ held, k advances
    assert seeker.k == k + 1 and np.array_equal(seeker.delta_hat, held)
    seeker.reset()                                  # back to δ̂(0)
    assert seeker.delta_hat[0] == 0.5
    _drive(seeker, cost, 200)
    clamped = _seeker(estimator, delta_hat_initial=0.5, **{"extremum_seeker.delta_hat_max": 1.0,
                                                          "extremum_seeker.gain": 1e3})
    history = _drive(clamped, cost, 600)
    assert history.max() <= 1.0 and history.min() >= 0.0


@pytest.mark.parametrize("estimator", NEW)
def test_rows_of_a_batch_equal_single_runs_step_by_step(estimator):
    starts = np.array([0.5, 3.5])
    batch = _seeker(estimator, batch=2, delta_hat_initial=starts)
    rows = _drive(batch, MAPS["v_shaped"], 500)
    for i, start in enumerate(starts):
        single = _seeker(estimator, delta_hat_initial=float(start))
        np.testing.assert_array_equal(_drive(single, MAPS["v_shaped"], 500)[0], rows[i])


@pytest.mark.parametrize("model", ("physical", "clmoesp"))
def test_fast_yaml_converges_within_15_s_from_below_and_above_on_both_models(model):
    result, times, final_cost = run_cases(model, "secant", [0.0, 4.0], es_time=30.0)
    assert np.all(times <= 15.0), times
    assert np.all(np.abs(result["delta_hat"][:, -1] - 2.0) <= 0.1)
    j0 = run_cases(model, "secant", [0.0], es_time=0.5)[2][0]          # J(δ̂ = 0) before the ES
    assert np.all(final_cost <= j0 / 100.0), (final_cost, j0)


def test_convergence_time_is_measured_from_the_start_and_infinite_when_outside_at_the_end():
    dh = np.array([[0.0, 0.0, 1.95, 2.2, 2.05, 2.0], [0.0, 2.0, 2.0, 2.0, 2.0, 3.0]])
    np.testing.assert_allclose(convergence_time(dh, 2.0, 1, 0.5), [1.5, np.inf])
