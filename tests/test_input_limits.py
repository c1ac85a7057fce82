"""Input limits a robot driver needs: u saturated at the actuator's limit, an implausible θ
refused by the seeker, so J, ξ and δ̂ stay finite whatever arrives."""

import numpy as np

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.loop import build_plant, build_seeker
from deadzone_es_ros.core.simulation import simulate


def test_u_beyond_the_actuator_limit_is_saturated_not_applied():
    plant = build_plant(build_config({"actuator_limit": 5.0, "true_dead_zone": 0.0}))
    for u, applied in ((1e308, 5.0), (-1e308, -5.0), (3.0, 3.0)):
        u_applied, y, theta = plant.step(np.array([u]))
        assert u_applied[0] == applied and np.all(np.isfinite(y))


def test_the_default_actuator_limit_leaves_every_thesis_run_unchanged():
    base = {"simulation.t_end": 30.0, "extremum_seeker.start_time": 5.0}
    limited = simulate(build_config(base))
    unlimited = simulate(build_config({**base, "actuator_limit": 1e6}))
    assert np.array_equal(limited["u_applied"], unlimited["u_applied"])


def test_the_seeker_refuses_theta_beyond_its_plausible_bound_and_nan():
    seeker = build_seeker(build_config({"extremum_seeker.theta_limit": 2.0}))
    assert seeker.accepts(1.9) and seeker.accepts(-2.0)
    assert not seeker.accepts(1e308) and not seeker.accepts(float("nan")) and not seeker.accepts(float("inf"))


def test_the_latency_histogram_gives_percentiles_to_within_a_bin_in_fixed_memory():
    from deadzone_es_ros.core.summary import Histogram, percentiles

    rng = np.random.default_rng(0)
    samples = rng.exponential(800.0, 50_000)
    histogram = Histogram(width=10.0, bins=10_000)
    for value in samples:
        histogram.add(value)
    exact = percentiles(samples)
    for key, value in histogram.percentiles().items():
        assert 0 <= value - exact[key] <= 10.0
    assert histogram.counts.nbytes == 80_000 and len(histogram) == 50_000
