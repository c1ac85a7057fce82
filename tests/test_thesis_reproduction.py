"""The offline simulator against the numbers of chapter 4 (see the README's reproduction table)."""

import numpy as np
import pytest

from deadzone_es_ros.io.parameter_files import load_config
from deadzone_es_ros.core.simulation import simulate, simulate_batch, static_cost_map

from .paths import CLMOESP, PHYSICAL

FIXED = {"extremum_seeker.start_time": -1.0, "simulation.t_end": 200.0}


def _fixed_run(paths, delta_hat, **extra):
    config = load_config(paths, **FIXED, **{"extremum_seeker.delta_hat_initial": delta_hat}, **extra)
    return simulate(config)


@pytest.mark.parametrize("delta_hat, peak", [(0.0, 0.094), (1.0, 0.047)])
def test_physical_model_limit_cycle_amplitude_without_and_with_partial_compensation(delta_hat, peak):
    """§4.4.1 / Fig 4.4: 0.1 rad without compensation, 0.05 rad with δ̂ = 1 (true δ = 2)."""
    result = _fixed_run([PHYSICAL], delta_hat)
    assert result.stopped_reason is None
    assert np.max(np.abs(result["theta"][-5000:])) == pytest.approx(peak, abs=0.002)


def test_physical_model_oscillation_dies_out_with_exact_compensation():
    result = _fixed_run([PHYSICAL], 2.0)
    assert np.max(np.abs(result["theta"][-5000:])) < 1e-9


@pytest.fixture(scope="module")
def thesis_es_run():
    return simulate(load_config([PHYSICAL], **{"simulation.t_end": 1000.0, "extremum_seeker.start_time": 200.0}))


def test_physical_model_es_converges_near_the_true_dead_zone(thesis_es_run):
    """§4.4.2 / Fig 4.5: δ̂ → 2.06 (thesis); the vibration is suppressed."""
    assert 2.0 <= thesis_es_run["delta_hat"][-1] <= 2.2


def test_physical_model_es_reduces_the_cost_by_two_orders_of_magnitude(thesis_es_run):
    cost = thesis_es_run["cost"]
    assert cost[19_999] / cost[-1] >= 100.0


def test_delta_hat_stays_fixed_before_the_es_starts(thesis_es_run):
    assert np.all(thesis_es_run["delta_hat"][:20_000] == 0.0)
    assert np.all(thesis_es_run["delta"][:20_000] == 0.0)


@pytest.mark.parametrize("paths", [[PHYSICAL], [PHYSICAL, CLMOESP]], ids=["physical", "clmoesp"])
def test_static_cost_map_has_its_minimum_at_the_true_dead_zone(paths):
    delta_hats = np.round(np.arange(0.0, 3.0 + 1e-9, 0.01), 2)
    costs = static_cost_map(load_config(paths), delta_hats, t_end=100.0)
    assert delta_hats[np.argmin(costs)] == pytest.approx(2.0, abs=0.02)
    assert costs[0] > 100 * costs.min()


def test_clmoesp_cost_without_compensation_matches_the_thesis_only_for_theta_as_fifth_state():
    """§4.5.3 uses J(δ̂ = 0) = 0.1134. Of the five states × two Kalman inputs, only
    θ = x5 with the applied input gives a bounded limit cycle with that RMS."""
    matches = []
    for theta_state in range(5):
        for kalman_input in ("applied", "command"):
            result = _fixed_run([PHYSICAL, CLMOESP], 0.0, **{"clmoesp.theta_state": theta_state,
                                                               "controller.kalman_input": kalman_input})
            if result.stopped_reason is None:
                mean_cost = result["cost"][-10_000:].mean()
                if abs(mean_cost - 0.1134) < 0.003:
                    matches.append((theta_state, kalman_input, mean_cost))
    assert [(s, k) for s, k, _ in matches] == [(4, "applied")]
    assert matches[0][2] == pytest.approx(0.1134, abs=0.002)


@pytest.fixture(scope="module")
def clmoesp_gain_runs():
    config = load_config([PHYSICAL, CLMOESP], **{"simulation.t_end": 1000.0})
    return simulate_batch(config, gain=np.array([1.0, 3.0]))


def test_clmoesp_es_with_gain_one_converges_to_the_true_dead_zone(clmoesp_gain_runs):
    delta_hat = clmoesp_gain_runs["delta_hat"][0]
    assert delta_hat[-1] == pytest.approx(2.0, abs=0.05)
    assert np.ptp(delta_hat[-10_000:]) < 0.01


def test_clmoesp_es_with_the_thesis_gain_three_does_not_settle_at_the_true_dead_zone(clmoesp_gain_runs):
    delta_hat = clmoesp_gain_runs["delta_hat"][1]
    assert abs(delta_hat[-1] - 2.0) > 0.5


def test_batched_rows_match_single_runs():
    config = load_config([PHYSICAL], **{"simulation.t_end": 300.0})
    gains = np.array([1.0, 3.0, 5.0])
    batch = simulate_batch(config, gain=gains)
    for row, gain in enumerate(gains):
        single = simulate(config.with_overrides(**{"extremum_seeker.gain": gain}))
        np.testing.assert_allclose(batch["delta_hat"][row], single["delta_hat"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(batch["theta"][row], single["theta"], rtol=0, atol=1e-9)


def test_seeded_noise_makes_runs_repeatable_and_different_from_the_noiseless_run():
    config = load_config([PHYSICAL], **{"simulation.t_end": 30.0, "measurement_noise_std": 1e-3, "seed": 7})
    first, second = simulate(config), simulate(config)
    np.testing.assert_array_equal(first["theta"], second["theta"])
    noiseless = simulate(config.with_overrides(measurement_noise_std=0.0))
    assert not np.array_equal(first["theta"], noiseless["theta"])
