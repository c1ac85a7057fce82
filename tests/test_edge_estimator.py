"""The edge estimator (issue 20) on synthetic cost maps, and the parsing of bench es --cases.

θ is driven so that the seeker's RMS measurements see the map (plus Gaussian noise when asked):
θ(k) = J_map(δ(k)) + n(k). The one-sided map has the physical model's shape: 0.025 per unit
below δ* = 2, 1.1e-6 per unit above; the noise level 1.1e-4 is the physical model's noise floor
under σ = 1e-3 sensor noise (docs/extremum_seeking.md).
"""

import subprocess
import sys

import numpy as np
import pytest

from deadzone_es_ros.benchmarks.es_cases import hour_statistics, parse_cases, settle_time
from deadzone_es_ros.cli.errors import CliError
from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.estimators import ESTIMATORS, EdgeEstimator
from deadzone_es_ros.core.extremum_seeker import ExtremumSeeker

EDGE = {"extremum_seeker.estimator": "edge", "extremum_seeker.start_time": 0.0, "extremum_seeker.period": 60,
        "extremum_seeker.cost_window": 4, "extremum_seeker.stale_periods": 5, "extremum_seeker.gain": 1.0,
        "extremum_seeker.hold_period": 10, "extremum_seeker.hold_settle": 0.0, "extremum_seeker.hold_measure": 1,
        "extremum_seeker.hold_tolerance": 0.05, "extremum_seeker.hold_max": 4, "extremum_seeker.probe_step": 0.5,
        "extremum_seeker.step_limit": 2.0, "extremum_seeker.edge_margin": 0.04, "extremum_seeker.watch_holds": 3,
        "extremum_seeker.edge_slope": 0.0}   # model-free (the physical model's preset prior is 0.025)


def one_sided(edge):
    return lambda d: np.where(d < edge, 0.025 * (edge - d), 1.1e-6 * (d - edge))


def v_shaped(edge):
    return lambda d: np.where(d < edge, 0.057 * (edge - d), 0.028 * (d - edge))


def _seeker(starts, **overrides):
    config = build_config({**EDGE, **overrides}).seeker
    return ExtremumSeeker(config, batch=len(starts), delta_hat_initial=np.asarray(starts, float))


def _drive(seeker, cost_map, steps, noise=0.0, seed=0, edge_at=None):
    """δ̂ per step; ``edge_at(k)`` (optional) gives the map of step k (a moving δ*)."""
    rng = np.random.default_rng(seed)
    history = np.zeros((seeker.batch, steps))
    for k in range(steps):
        current = cost_map if edge_at is None else edge_at(k)
        theta = current(seeker.delta) + (rng.normal(0.0, noise, seeker.batch) if noise else 0.0)
        history[:, k] = seeker.step(theta).delta_hat
    return history


def test_edge_is_registered_with_its_settings_in_the_parameter_table():
    assert ESTIMATORS["edge"] is EdgeEstimator
    config = build_config(EDGE).seeker
    assert (config.significance, config.edge_margin, config.watch_holds) == (0.01, 0.04, 3)


@pytest.mark.parametrize("shape", (one_sided, v_shaped))
def test_noise_free_it_settles_just_above_the_edge_from_below_and_above_and_stays(shape):
    history = _drive(_seeker([0.0, 1.0, 3.0, 4.0]), shape(2.0), 1500)
    tail = history[:, -500:]
    assert np.all(np.abs(tail - 2.0) <= 0.1), history[:, -1]
    # just above the edge: most of the time at or above it (below only to re-measure it, in the band)
    above = np.mean(tail >= 2.0 - 1e-9, axis=1)
    assert np.all(above >= 0.5), above


def test_under_noise_on_the_flat_side_it_goes_down_to_the_edge_and_never_wanders_up():
    starts = [3.0, 4.0]
    history = _drive(_seeker(starts), one_sided(2.0), 3000, noise=1.1e-4, seed=3)
    assert np.all(history.max(axis=1) <= np.array(starts) + 1e-12)  # never more compensation than at the start
    assert np.all(np.abs(history[:, -1500:] - 2.0) <= 0.1), history[:, -1]


def test_it_estimates_the_noise_of_its_j_from_repeated_blocks():
    seeker = _seeker([2.5])
    _drive(seeker, one_sided(2.0), 1500, noise=1e-3, seed=1)
    sigma = seeker.estimator._sigma(0)
    # the RMS of 10 samples of N(0, 1e-3): its spread is about 1e-3 / sqrt(2 * 10) ~ 2.2e-4
    assert 1e-4 < sigma < 5e-4, sigma


def test_a_difference_within_the_noise_is_not_significant_and_one_beyond_it_is():
    estimator = _seeker([2.0]).estimator
    estimator.pairs[0] = [1e-5, -1e-5] * 5                         # σ ≈ 1.05e-5
    assert not estimator.differs(0, 1.0e-4, 1.2e-4)                # 2e-5 < z σ = 2.33 σ
    assert estimator.differs(0, 1.0e-4, 1.5e-4)


@pytest.mark.parametrize("new_edge", (2.6, 1.5))
def test_it_follows_a_step_of_the_dead_zone_up_and_down(new_edge):
    change = 1500
    maps = (one_sided(2.0), one_sided(new_edge))
    history = _drive(_seeker([4.0]), maps[0], 4000, edge_at=lambda k: maps[k >= change])
    assert abs(history[0, change - 1] - 2.0) <= 0.1
    assert np.all(np.abs(history[0, -800:] - new_edge) <= 0.1), history[0, -1]


def test_a_jump_below_the_edge_is_never_larger_than_the_step_limit():
    history = _drive(_seeker([4.0], **{"extremum_seeker.step_limit": 0.5}), one_sided(1.0), 2500)
    assert np.all(np.abs(np.diff(history[0])) <= 0.5 + 1e-12)
    assert history.min() >= 1.0 - 0.5 - 1e-12


def test_the_anti_windup_bounds_hold_it_where_the_edge_lies_outside_them():
    seeker = _seeker([1.0], **{"extremum_seeker.delta_hat_max": 1.8})
    history = _drive(seeker, one_sided(2.5), 1500)
    assert history.max() <= 1.8 and history[0, -1] == pytest.approx(1.8)


def test_reset_forgets_the_points_and_returns_to_delta_hat_initial():
    seeker = _seeker([4.0])
    _drive(seeker, one_sided(2.0), 600)
    assert seeker.estimator.points[0]
    seeker.reset()
    assert seeker.delta_hat[0] == 4.0 and seeker.estimator.points[0] == [] and seeker.estimator.pairs[0] == []


def test_disabled_it_holds_delta_hat_and_enabled_again_it_resumes():
    seeker = _seeker([4.0])
    _drive(seeker, one_sided(2.0), 100)
    seeker.set_enabled(False)
    held = seeker.delta_hat.copy()
    frozen = _drive(seeker, one_sided(2.0), 300)
    assert np.all(frozen == held[:, None]) and np.all(seeker.delta == held)
    seeker.set_enabled(True)
    assert np.abs(_drive(seeker, one_sided(2.0), 1500)[0, -1] - 2.0) <= 0.1


def test_stale_theta_freezes_it_until_the_cost_window_is_refilled():
    seeker = _seeker([4.0])
    _drive(seeker, one_sided(2.0), 100)
    assert seeker.theta_silent(1e9)
    before = seeker.delta_hat.copy()
    for _ in range(seeker.config.cost_window):
        seeker.step(np.array([1e-6]))
        assert np.array_equal(seeker.delta_hat, before)


# -- bench es --cases -------------------------------------------------------------------------------
def test_cases_parse_into_known_names_in_order_without_repeats():
    assert parse_cases("noise, step,noise") == ["noise", "step"]
    assert parse_cases("table,hour") == ["table", "hour"]


@pytest.mark.parametrize("text", ("bogus", "noise,bogus", " , "))
def test_an_unknown_or_empty_case_list_is_refused(text):
    with pytest.raises(CliError, match="--cases"):
        parse_cases(text)


def test_bench_es_with_a_bad_case_says_so_in_one_line_and_exits_2():
    proc = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "bench", "es", "--cases", "nosie"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "--cases" in proc.stderr and "nosie" in proc.stderr


def test_settle_time_counts_from_the_change_until_it_stays_inside():
    error = np.array([[0.5, 0.3, 0.05, 0.2, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.5]])
    np.testing.assert_allclose(settle_time(error, 1, 0.5), [1.5, np.inf])


def test_hour_statistics_measure_time_outside_the_worst_error_and_a_trend():
    error = np.concatenate([np.full(10, 1.0), np.zeros(980), np.full(10, 0.2)])
    stats = hour_statistics(error, 1.0)
    assert stats["first_s"] == 10.0 and stats["outside_percent"] == pytest.approx(10 / 990 * 100)
    assert stats["max_abs"] == pytest.approx(0.2) and sum(stats["counts"]) == 990
    drifting = hour_statistics(np.linspace(0.0, 0.09, 3600), 1.0)
    assert drifting["slope_per_hour"] == pytest.approx(0.09, rel=1e-3)


# -- the prior steep-side slope (extremum_seeker.edge_slope) ------------------------------------------
def _first_inside(history, edge, tol=0.1):
    """Per row, the first step from which δ̂ stays within ±tol of the edge (len if never)."""
    out = []
    for row in history:
        bad = np.flatnonzero(np.abs(row - edge) > tol)
        out.append(0 if bad.size == 0 else bad[-1] + 1)
    return np.array(out)


def test_with_the_prior_slope_one_point_below_gives_the_edge_sooner_than_without():
    starts, steps = [3.0, 4.0], 1200
    without = _drive(_seeker(starts), one_sided(1.3), steps)
    prior = _drive(_seeker(starts, **{"extremum_seeker.edge_slope": 0.025}), one_sided(1.3), steps)
    assert np.all(np.abs(prior[:, -300:] - 1.3) <= 0.1) and np.all(np.abs(without[:, -300:] - 1.3) <= 0.1)
    first_prior, first_without = _first_inside(prior, 1.3), _first_inside(without, 1.3)
    assert np.all(first_prior <= first_without) and np.any(first_prior < first_without), (first_prior,
                                                                                        first_without)


def test_a_prior_slope_wrong_by_less_than_a_factor_of_two_still_settles_at_the_edge():
    for wrong in (0.015, 0.04):                      # the map's slope is 0.025
        history = _drive(_seeker([0.0, 4.0], **{"extremum_seeker.edge_slope": wrong}), one_sided(2.0), 2000)
        assert np.all(np.abs(history[:, -500:] - 2.0) <= 0.1), (wrong, history[:, -1])


def test_with_a_prior_a_learned_slope_stays_within_a_factor_of_two_of_it():
    seeker = _seeker([4.0], **{"extremum_seeker.edge_slope": 0.025})
    _drive(seeker, one_sided(2.0), 2000, noise=1.1e-4, seed=4)
    assert 0.0125 <= seeker.estimator.slope[0] <= 0.05


def test_under_noise_with_the_prior_it_never_wanders_up_and_settles():
    starts = [3.0, 4.0]
    history = _drive(_seeker(starts, **{"extremum_seeker.edge_slope": 0.025}), one_sided(2.0), 3000,
                     noise=1.1e-4, seed=3)
    assert np.all(history.max(axis=1) <= np.array(starts) + 1e-12)
    assert np.all(np.abs(history[:, -1500:] - 2.0) <= 0.1), history[:, -1]


# -- on the models (robust.yaml with the models' prior slopes) -------------------------------------------
@pytest.mark.parametrize("model, target, starts", (("physical", 1.0, (3.0, 4.0)), ("physical", 2.0, (4.0,)),
                                                   ("clmoesp", 3.0, (0.0,))))
def test_on_the_models_noise_free_it_is_inside_the_band_within_15_s_and_stays(model, target, starts):
    from deadzone_es_ros.benchmarks.es_cases import case_config, run

    config = case_config(model, 60.0, target)
    assert config.seeker.edge_slope > 0.0                    # the model's prior (physical.yaml, clmoesp.yaml)
    delta_hat, width = run(config, starts)
    times = settle_time(delta_hat - width, config.seeker.start_step, config.sample_time)
    assert np.all(times <= 15.0), times


def test_hour_statistics_count_from_the_first_stay_inside_not_from_a_pass_through_the_band():
    # the first descent passes through ±0.1 for 5 s, dips 2 below, then stays inside
    error = np.concatenate([np.full(10, 2.0), np.zeros(5), np.full(10, -2.0), np.zeros(975)])
    stats = hour_statistics(error, 1.0, converged_s=30.0)
    assert stats["first_s"] == 25.0 and stats["max_abs"] == 0.0 and stats["outside_percent"] == 0.0
    never = hour_statistics(np.full(20, 0.5), 1.0, converged_s=30.0)
    assert never["first_s"] == 20.0 and never["max_abs"] == float("inf")


# -- the edge's drift rate (extremum_seeker.edge_drift_max) ----------------------------------------------
PRIOR = {"extremum_seeker.edge_slope": 0.025}


def _drive_rates(seeker, edge_at, steps, noise=0.0, seed=0):
    """δ̂ and the estimator's drift rate [per sample] per step, the one-sided map's edge at ``edge_at(k)``."""
    rng = np.random.default_rng(seed)
    history, rates = np.zeros(steps), np.zeros(steps)
    for k in range(steps):
        theta = one_sided(edge_at(k))(seeker.delta) + (rng.normal(0.0, noise, 1) if noise else 0.0)
        history[k] = seeker.step(theta).delta_hat[0]
        rates[k] = seeker.estimator.rate[0]
    return history, rates


def _ramp(k):   # 2 → 3 from step 2000 to 6000 (0.025 per s at Ts = 0.01 s)
    return 2.0 + min(max(k - 2000, 0), 4000) / 4000


@pytest.mark.parametrize("noise", (0.0, 1.1e-4))
def test_with_a_drift_rate_a_ramping_edge_is_followed_within_the_band_and_without_it_is_not(noise):
    steps = 9000
    edge = np.array([_ramp(k) for k in range(steps)])
    errors = {}
    for drift in (0.0, 0.05):
        history, rates = _drive_rates(_seeker([4.0], **PRIOR, **{"extremum_seeker.edge_drift_max": drift}),
                                      _ramp, steps, noise, seed=2)
        errors[drift] = np.abs(history - edge)[2500:7000].max()    # caught up: from 5 s after the ramp's start
        if drift:
            assert np.all(np.abs(rates) <= drift * 0.01 + 1e-15)   # the rate stays within its bound
            assert np.median(rates[4000:6000]) > 0.5 / 4000         # the ramp's rate (1/4000 per sample) found
    assert errors[0.05] <= 0.1 < errors[0.0], errors


def test_noise_alone_gives_no_drift_rate():
    history, rates = _drive_rates(_seeker([3.0], **PRIOR, **{"extremum_seeker.edge_drift_max": 0.05}),
                                  lambda k: 2.0, 12000, noise=1.1e-4, seed=4)
    assert np.all(rates == 0.0), np.abs(rates).max()
    assert np.all(np.abs(history[-6000:] - 2.0) <= 0.1)


def test_a_step_of_the_edge_is_not_a_ramp_it_resets_the_rate():
    # the ramp gives a rate; a step of −0.6 at its end is followed without carrying the rate on
    def edge_at(k):
        return _ramp(k) - (0.6 if k >= 6000 else 0.0)

    seeker = _seeker([4.0], **PRIOR, **{"extremum_seeker.edge_drift_max": 0.05})
    history, rates = _drive_rates(seeker, edge_at, 10000)
    assert rates[5900] > 0.0                                   # tracking the ramp before the step
    assert np.all(rates[7000:] == 0.0), rates[7000:].max()     # the step reset it: no drift afterwards
    assert np.all(np.abs(history[8000:] - 2.4) <= 0.1), history[-1]


def test_without_a_drift_bound_no_rate_is_ever_estimated():
    seeker = _seeker([4.0], **PRIOR)       # edge_drift_max 0: the table's default
    _, rates = _drive_rates(seeker, _ramp, 7000)
    assert np.all(rates == 0.0)
