"""The Kalman-filter input study (docs/kalman_input.md, scripts/kalman_input_study): the static
maps J(δ̂) it draws, on a few points. They carry the docs' explanation: fed the command, the
map's minimum leaves the true δ = 2; fed the compensator's own dead-zone model, it is at δ,
where the loop is the applied-input loop; a δ̂ at which the robot falls is NaN, not a number
from a run cut short."""

import numpy as np

from deadzone_es_ros.benchmarks import kalman_input as study
from deadzone_es_ros.io.parameter_files import load_config

GRID = np.array([0.5, 1.5, 2.0, 2.5])


def _map(model, feed, grid=GRID):
    return study.static_map(load_config(study._files(model), **{"controller.kalman_input": feed}), grid, t_end=40.0)


def test_fed_the_compensator_model_the_static_map_has_its_minimum_at_the_true_dead_zone():
    costs = _map("physical", "compensator_model")
    assert GRID[np.argmin(costs)] == 2.0 and costs[2] < 1e-9        # the initial transient, decaying
    assert costs[0] > costs[1] > costs[2] < costs[3]


def test_fed_the_command_the_static_map_has_its_minimum_away_from_the_true_dead_zone():
    costs = _map("physical", "command")
    assert GRID[np.argmin(costs)] == 0.5 and costs[2] > 1e-7        # J(δ) is no longer ~0


def test_a_delta_hat_at_which_the_robot_falls_is_nan_in_the_map():
    costs = _map("clmoesp", "compensator_model", np.array([0.0, 2.0]))
    assert np.isnan(costs[0]) and np.isfinite(costs[1])
    assert np.isnan(_map("clmoesp", "command", np.array([2.0]))).all()


def test_the_study_table_names_a_fall_and_the_balancing_range():
    rows = [{"model": "clmoesp", "seeker": "fast.yaml", "kalman_input": "command", "delta_hat_final": 0.0,
             "cost_initial": 1.6, "cost_final": 1.6, "convergence_time_s": None, "fell": "tilt"}]
    grid = np.array([0.0, 1.0, 2.0, 3.0])
    text = study.as_markdown(rows, {"clmoesp": {"command": np.full(4, np.nan),
                                                "compensator_model": np.array([np.nan, np.nan, 1e-17, np.nan])}},
                             grid)
    assert "fell (tilt stop)" in text and "falls at every δ̂" in text and "2.00–2.00 (1 of 4)" in text
