"""Dead-zone D_δ (eq 2.1) and its right inverse D̂_δ (eq 2.2)."""

import numpy as np
import pytest

from deadzone_es_ros.core.dead_zone import dead_zone, dead_zone_inverse

RNG = np.random.default_rng(20140808)
SIGNALS = RNG.normal(0.0, 5.0, 10_000)


@pytest.mark.parametrize("delta", [0.0, 0.5, 2.0, 7.25])
def test_dead_zone_of_its_right_inverse_is_identity(delta):
    np.testing.assert_allclose(dead_zone(dead_zone_inverse(SIGNALS, delta), delta), SIGNALS, rtol=0, atol=1e-12)


@pytest.mark.parametrize("delta", [0.5, 2.0])
def test_dead_zone_and_inverse_are_odd(delta):
    np.testing.assert_array_equal(dead_zone(-SIGNALS, delta), -dead_zone(SIGNALS, delta))
    np.testing.assert_array_equal(dead_zone_inverse(-SIGNALS, delta), -dead_zone_inverse(SIGNALS, delta))


def test_dead_zone_matches_the_three_pieces_of_eq_2_1():
    delta = 2.0
    u = np.array([-5.0, -2.0, -1.0, 0.0, 1.5, 2.0, 2.5, 10.0])
    np.testing.assert_array_equal(dead_zone(u, delta), [-3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 8.0])


def test_inverse_adds_delta_with_the_sign_of_the_input_and_keeps_zero():
    np.testing.assert_array_equal(dead_zone_inverse(np.array([-1.0, 0.0, 0.25]), 2.0), [-3.0, 0.0, 2.25])


def test_delta_broadcasts_per_batch_row():
    u = np.array([3.0, 3.0, 3.0])
    np.testing.assert_array_equal(dead_zone(u, np.array([0.0, 1.0, 4.0])), [3.0, 2.0, 0.0])
