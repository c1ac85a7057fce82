"""bench es --cases twin (issue 20 on the nonlinear twin): the case is selectable and in 'all', and the
twin's static map, which gives its target δ*_twin, finds the minimum and moves with the scheduled widths."""

import numpy as np
import pytest

from deadzone_es_ros.benchmarks.es_cases import ALL, CASES, parse_cases
from deadzone_es_ros.benchmarks.es_twin import block_rms, twin_static_map
from deadzone_es_ros.core import kernels


def test_the_twin_case_is_a_case_name_and_part_of_all():
    assert parse_cases("twin") == ["twin"] and parse_cases("step, twin,step") == ["step", "twin"]
    assert "twin" in ALL and "twin" in CASES


def test_block_rms_is_the_rms_of_whole_consecutive_blocks():
    theta = np.array([[0.0, 9.0, 3.0, 4.0, 1.0, 1.0, 5.0]])
    np.testing.assert_allclose(block_rms(theta, 1, 3), [[np.sqrt((81 + 9 + 16) / 3), np.sqrt((1 + 1 + 25) / 3)]])


@pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")
def test_the_twins_static_map_has_its_minimum_below_the_cliff_and_moves_with_the_scheduled_widths():
    grid = np.array([0.0, 1.9, 2.1, 2.5, 2.7])
    base = twin_static_map(0.0, grid, t_end=40.0)
    moved = twin_static_map(0.6, grid, t_end=40.0)
    assert base["path"] == "compiled" and base["argmin"] == 1.9 and moved["argmin"] == 2.5
    J, K = base["J"], moved["J"]
    assert J[2] > 3 * J[1] and J[1] < J[0]                # the cliff just above δ−..δ: J jumps past 1.9
    assert K[1] > K[3] and K[4] > 3 * K[3]                # +0.6 on both widths: the cliff is past 2.5
    assert base["sigma_min"] > 0 and base["near"][1] == 1.9


def test_a_pass_through_the_band_is_not_a_convergence_of_the_long_run():
    from deadzone_es_ros.benchmarks.es_cases import CONVERGED_S, hour_statistics

    ts = 0.01
    error = np.full(int(3 * CONVERGED_S / ts), -1.9)
    error[100:600] = 0.05                         # 5 s inside ±0.1, then down to the bound again
    stats = hour_statistics(error, ts)
    assert stats["first_s"] == error.size * ts and np.isnan(stats["outside_percent"])
    error[1000:] = 0.05                           # then inside for good
    assert hour_statistics(error, ts)["first_s"] == 1000 * ts
