"""The discrete MOPP extremum seeker (eqs 3.3–3.15) step by step."""

import numpy as np
import pytest

from deadzone_es_ros.core.config import ExtremumSeekerConfig
from deadzone_es_ros.core.extremum_seeker import ExtremumSeeker
from deadzone_es_ros.core.estimators import MovingSum


def _config(**changes):
    base = dict(amplitude=0.25, period=40, gain=2.0, phase=3, cost_window=8, start_step=0,
                delta_hat_initial=0.0, delta_hat_min=-10.0, delta_hat_max=10.0,
                mopp_fill="continuous", stale_periods=5, estimator="mopp", sample_time=0.01)
    base.update(changes)
    return ExtremumSeekerConfig(**base)


def test_moving_sum_equals_the_window_sum_across_many_wraps():
    rng = np.random.default_rng(1)
    values = rng.normal(size=(3, 1000))
    window = MovingSum(7, 3)
    for k in range(values.shape[1]):
        total = window.push(values[:, k])
        np.testing.assert_allclose(total, values[:, max(0, k - 6):k + 1].sum(axis=1), rtol=0, atol=1e-12)


def test_step_implements_rms_cost_mopp_average_and_integrator():
    cfg = _config()
    seeker = ExtremumSeeker(cfg)
    rng = np.random.default_rng(2)
    theta = rng.normal(0.0, 0.1, 300)
    N, L, a, K, phi = cfg.cost_window, cfg.period, cfg.amplitude, cfg.gain, cfg.phase
    costs, products = [], []
    delta_hat = cfg.delta_hat_initial
    for k, th in enumerate(theta):
        applied = seeker.delta[0]
        assert applied == pytest.approx(delta_hat + a * np.cos(2 * np.pi * k / L), abs=1e-12)   # eq 3.5
        out = seeker.step(np.array([th]))
        J = np.sqrt(np.sum(theta[max(0, k - N + 1):k + 1] ** 2) / N)                         # eq 3.3
        costs.append(J)
        products.append(a * np.cos(2 * np.pi * (k - phi) / L) * J)                            # eq 3.9
        xi = np.sum(products[max(0, k - L + 1):]) / L                                         # eq 3.11
        delta_hat = delta_hat - K * xi                                                        # eq 3.15
        assert out.cost[0] == pytest.approx(J, abs=1e-12)
        assert out.gradient[0] == pytest.approx(xi, abs=1e-12)
        assert out.delta_hat[0] == pytest.approx(delta_hat, abs=1e-10)


def test_before_the_start_step_delta_is_delta_hat_without_dither_and_frozen():
    seeker = ExtremumSeeker(_config(start_step=50, delta_hat_initial=1.5))
    for _ in range(50):
        assert seeker.delta[0] == 1.5
        out = seeker.step(np.array([0.3]))
        assert out.delta_hat[0] == 1.5
    assert seeker.delta[0] == pytest.approx(1.5 + 0.25 * np.cos(2 * np.pi * 50 / 40))


def test_integrator_state_is_clamped_so_it_leaves_the_bound_at_once():
    seeker = ExtremumSeeker(_config(delta_hat_min=0.0, delta_hat_max=1.0, gain=1000.0))
    seeker.delta_hat[:] = 1.0
    seeker.step(np.array([1.0]))
    hit = seeker.delta_hat[0]
    assert 0.0 <= hit <= 1.0
    for _ in range(200):
        seeker.step(np.array([1.0]))
        assert 0.0 <= seeker.delta_hat[0] <= 1.0


def test_restart_policy_empties_the_mopp_window_at_es_start():
    cfg = _config(start_step=100, mopp_fill="restart")
    seeker = ExtremumSeeker(cfg)
    for _ in range(100):
        out = seeker.step(np.array([0.2]))
        assert out.gradient[0] == 0.0
    out = seeker.step(np.array([0.2]))
    d2 = cfg.amplitude * np.cos(2 * np.pi * (100 - cfg.phase) / cfg.period)
    assert out.gradient[0] == pytest.approx(d2 * out.cost[0] / cfg.period, abs=1e-15)


def test_disable_holds_delta_hat_without_dither_and_reset_restores_the_initial_estimate():
    seeker = ExtremumSeeker(_config(delta_hat_initial=0.5))
    for k in range(30):
        seeker.step(np.array([0.1 * np.sin(k)]))
    held = seeker.delta_hat.copy()
    seeker.set_enabled(False)
    assert seeker.delta[0] == held[0]
    for _ in range(10):
        out = seeker.step(np.array([0.5]))
        assert out.delta_hat[0] == held[0] and out.delta[0] == held[0]
    seeker.reset()
    assert seeker.delta_hat[0] == 0.5 and seeker.delta[0] == 0.5


def test_skip_advances_the_dither_phase_and_holds_delta_hat():
    seeker = ExtremumSeeker(_config())
    seeker.step(np.array([0.1]))
    held, k = seeker.delta_hat.copy(), seeker.k
    delta = seeker.skip()
    assert seeker.k == k + 1 and seeker.delta_hat[0] == held[0]
    assert delta[0] == pytest.approx(held[0] + 0.25 * np.cos(2 * np.pi * (k + 1) / 40))


def test_seeker_finds_the_minimum_of_a_static_cost_map():
    """Theorem 1 on a static plant θ(k) = δ(k) − 2.5: J is minimal at δ* = 2.5."""
    # φ = 5 ≈ the N/2 delay of the RMS window; K small enough that δ̂ is nearly constant over L.
    seeker = ExtremumSeeker(_config(amplitude=0.1, period=60, cost_window=10, phase=5, gain=0.3))
    for _ in range(20_000):
        seeker.step(seeker.delta - 2.5)
    assert seeker.delta_hat[0] == pytest.approx(2.5, abs=0.05)


def test_batched_seeker_rows_follow_their_own_gain():
    seeker = ExtremumSeeker(_config(), batch=2, gain=np.array([0.0, 3.0]))
    for k in range(200):
        seeker.step(np.array([0.2, 0.2]) * np.sin(0.3 * k))
    assert seeker.delta_hat[0] == 0.0 and seeker.delta_hat[1] != 0.0
