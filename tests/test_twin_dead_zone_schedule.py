"""plant.dead_zone_schedule on the nonlinear twin: the same offset Δδ(k) as the linear plant, added to
both widths (δ+, δ−), applied alike by the step object (the nodes) and the twin's compiled loop
(offline), bit for bit, and continued from the plant's own step index."""

import os

import numpy as np
import pytest

from deadzone_es_ros.core import kernels
from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.simulation import SIGNALS, build_loop, run_compiled, run_loop
from deadzone_es_ros.core.twin import NonlinearWheelPlant
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL, ROOT
from tests.test_dead_zone_schedule import assert_scheduled_batch_bit_identical

TWIN = os.path.join(ROOT, "config", "twin.yaml")
DRIFT = "step 30 +0.6; ramp 40 70 -0.02; random 10 80 3 0.3 5"


def test_the_twin_applies_the_scheduled_widths_to_both_sides_step_by_step():
    params = build_config({"plant.model": "nonlinear", "plant.dead_zone_positive": 2.0,
                           "plant.dead_zone_negative": 1.0, "plant.dead_zone_schedule": "step 0.02 +0.5"}).parameters
    plant = NonlinearWheelPlant(params, 0.0)
    widths, applied = [], []
    for u in (3.0, -3.0, 3.0, -3.0):
        positive, negative = plant.dead_zone_now
        widths.append((float(positive[0]), float(negative[0])))
        applied.append(float(plant.step(np.array([u]))[0][0]))
    assert widths == [(2.0, 1.0), (2.0, 1.0), (2.5, 1.5), (2.5, 1.5)]
    assert applied == [1.0, -2.0, 0.5, -1.5]
    plant.reset()                                   # reset() restarts the schedule's clock
    assert plant.k == 0 and float(plant.dead_zone_now[0][0]) == 2.0


def test_the_twins_offset_is_the_linear_plants_to_the_bit_and_never_makes_a_width_negative():
    schedule = {"plant.dead_zone_schedule": DRIFT + "; step 85 -5"}
    linear, _, _ = build_loop(load_config([PHYSICAL], **schedule))
    twin, _, _ = build_loop(load_config([PHYSICAL], **{"plant.model": "nonlinear", **schedule}))
    for k in range(0, 9_000, 7):
        linear.k = twin.k = k
        positive, negative = twin.dead_zone_now
        assert positive[0] == negative[0] == linear.dead_zone_now, k     # δ± = −1: true_dead_zone, as linear
    assert float(twin.dead_zone_now[0][0]) == 0.0                         # after "step 85 -5"


@pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")
def test_a_scheduled_twin_run_is_bit_identical_on_its_compiled_loop_and_the_objects_batched_rows_too():
    config = load_config([PHYSICAL, TWIN], **{"plant.dead_zone_schedule": DRIFT, "simulation.t_end": 90.0,
                                              "extremum_seeker.start_time": 20.0})
    assert_scheduled_batch_bit_identical(config, {"delta_hat_initial": np.array([1.0, 3.0])})


@pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")
def test_the_twins_compiled_loop_continues_the_schedule_from_the_plants_step_index():
    config = load_config([PHYSICAL, TWIN], **{"plant.dead_zone_schedule": "step 5 +0.7; ramp 6 20 0.01",
                                              "simulation.t_end": 30.0, "extremum_seeker.start_time": 8.0})
    whole, _, _ = run_loop(*build_loop(config), config.steps)
    plant, controller, seeker = build_loop(config)
    first, _, _ = run_loop(plant, controller, seeker, 1_234)
    assert plant.k == 1_234
    rest, _, _ = run_compiled(plant, controller, seeker, config.steps - 1_234)
    for name in SIGNALS:
        assert np.array_equal(np.concatenate([first[name], rest[name]], axis=1), whole[name]), name


def test_the_twin_takes_a_schedule_and_still_refuses_the_linear_plants_noise_in_one_line():
    build_config({"plant.model": "nonlinear", "plant.dead_zone_schedule": "ramp 0 10 0.01"})
    with pytest.raises(ConfigError) as info:
        build_config({"plant.model": "nonlinear", "plant.dead_zone_schedule": "ramp 0 10 0.01",
                      "process_noise_std": 0.01})
    assert str(info.value).startswith("parameter 'process_noise_std'") and "\n" not in str(info.value)
