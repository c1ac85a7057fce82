"""plant.dead_zone_schedule: a seeded, reproducible drift of the true dead-zone, applied alike by
the step objects (the nodes) and the compiled kernels (offline), and absent by default."""

import numpy as np
import pytest

from deadzone_es_ros.core import kernels
from deadzone_es_ros.core.dead_zone_schedule import parse_schedule
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.simulation import SIGNALS, build_loop, run_compiled, run_loop, simulate_batch
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL


def test_steps_and_ramps_add_up_in_the_order_written():
    schedule = parse_schedule("step 3 +0.6; ramp 4 7 0.5; step 10 -1.0")
    ks = np.array([0, 299, 300, 400, 500, 700, 800, 1000])
    offsets = schedule.offsets(ks, 0.01)
    np.testing.assert_allclose(offsets, [0, 0, 0.6, 0.6, 1.1, 2.1, 2.1, 1.1])
    assert schedule.offset(500, 0.01) == offsets[4]


def test_an_empty_schedule_is_none_and_the_default_plant_has_none():
    assert parse_schedule("") is None and parse_schedule(" ; ") is None
    plant, _, _ = build_loop(load_config([PHYSICAL]))
    assert plant.dead_zone_schedule is None and plant.dead_zone_now == 2.0


def test_random_steps_are_the_same_for_the_same_seed_and_differ_for_another():
    a = parse_schedule("random 0 100 5 0.5 7")
    b = parse_schedule("random 0 100 5 0.5 7")
    c = parse_schedule("random 0 100 5 0.5 8")
    assert a.steps == b.steps and a.steps != c.steps
    assert len(a.steps) == 5 and all(abs(size) == 0.5 and 0 <= t < 100 for t, size in a.steps)


def test_the_width_never_goes_negative():
    schedule = parse_schedule("step 0 -5")
    assert schedule.width(2.0, 10, 0.01) == 0.0


@pytest.mark.parametrize("text, needle", [
    ("stp 3 0.5", "unknown item 'stp 3 0.5'"),
    ("step 3", "needs 2 numbers"),
    ("ramp 5 4 0.1", "0 <= T0 < T1"),
    ("step x 0.5", "'x' in 'step x 0.5' is not a number"),
    ("random 0 10 2.5 0.5 1", "N must be an integer"),
    ("step -1 0.5", "T must be >= 0"),
    ("step inf 0.5", "must be finite"),
])
def test_a_bad_schedule_is_one_line_naming_the_parameter(text, needle):
    with pytest.raises(ConfigError) as info:
        load_config([PHYSICAL], **{"plant.dead_zone_schedule": text})
    message = str(info.value)
    assert message.startswith("parameter 'plant.dead_zone_schedule'") and needle in message
    assert "\n" not in message


def test_the_plant_applies_the_scheduled_width_step_by_step():
    config = load_config([PHYSICAL], **{"plant.dead_zone_schedule": "step 0.02 +0.5",
                                        "simulation.t_end": 1.0})
    plant, _, _ = build_loop(config)
    widths = []
    for _ in range(4):
        widths.append(float(plant.dead_zone_now))
        plant.step(np.array([3.0]))
    assert widths == [2.0, 2.0, 2.5, 2.5]


@pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")
def test_a_scheduled_run_is_bit_identical_on_the_kernels_and_the_objects_batched_rows_too():
    config = load_config([PHYSICAL], **{"plant.dead_zone_schedule": "step 30 +0.6; ramp 40 70 -0.02; "
                                        "random 10 80 3 0.3 5", "simulation.t_end": 90.0,
                                        "extremum_seeker.start_time": 20.0})
    assert_scheduled_batch_bit_identical(config, {"true_dead_zone": np.array([1.5, 2.0])})


def assert_scheduled_batch_bit_identical(config, rows):
    """The scheduled batch ``rows`` on the compiled path equals the objects' bit for bit, every
    signal and y, and the schedule does change the run."""
    compiled = simulate_batch(config, **rows, path="compiled")
    objects = simulate_batch(config, **rows, path="objects")
    for name in (*SIGNALS, "y"):
        assert np.array_equal(compiled[name], objects[name]), name
    plain = simulate_batch(config.with_overrides(**{"plant.dead_zone_schedule": ""}), **rows, path="compiled")
    assert not np.array_equal(plain["theta"], compiled["theta"])


@pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")
def test_the_kernels_continue_the_schedule_from_the_plants_step_index():
    config = load_config([PHYSICAL], **{"plant.dead_zone_schedule": "step 5 +0.7; ramp 6 20 0.01",
                                        "simulation.t_end": 30.0, "extremum_seeker.start_time": 8.0})
    whole, _, _ = run_loop(*build_loop(config), config.steps)
    plant, controller, seeker = build_loop(config)
    first, _, _ = run_loop(plant, controller, seeker, 1_234)
    rest, _, _ = run_compiled(plant, controller, seeker, config.steps - 1_234)
    for name in SIGNALS:
        assert np.array_equal(np.concatenate([first[name], rest[name]], axis=1), whole[name]), name
