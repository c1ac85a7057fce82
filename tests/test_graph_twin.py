"""The lockstep graph on the nonlinear twin (config/twin.yaml: every non-ideality on, noise
included) reproduces the offline simulator bit for bit: the plant node steps the same
NonlinearWheelPlant (core.loop.build_plant) whose kernels the compiled simulator fuses."""

import os

import numpy as np
import pytest

from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL, ROOT

pytestmark = pytest.mark.graph

TWIN = os.path.join(ROOT, "config", "twin.yaml")
# 1500 steps; ES from 5 s: the start and 10 s of adaptation
OVERRIDES = {"simulation.t_end": 15.0, "extremum_seeker.start_time": 5.0}


def test_lockstep_graph_on_the_twin_is_bit_identical_to_the_compiled_simulator(module_graph):
    reference = simulate(load_config([PHYSICAL, TWIN], **OVERRIDES))
    assert reference.extra["path"] == "compiled"
    g = module_graph(OVERRIDES, param_files=(PHYSICAL, TWIN), mode="lockstep")
    reason = g.run(timeout=600, stall_s=60)
    run = g.stop()
    assert reason == "done", (reason, run.observed.counts, g.log_tails())
    assert run.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, run.logs
    seen = run.observed
    for name in ("theta", "u", "delta", "delta_hat", "cost", "gradient"):
        assert np.array_equal(seen.series(name)[:reference.steps], reference[name]), name
    assert np.any(reference["delta_hat"] != 0.0)


def test_lockstep_graph_on_the_twin_follows_the_dead_zone_schedule_bit_for_bit(module_graph):
    """plant.dead_zone_schedule reaches the plant node, whose twin shifts both widths as the compiled loop does."""
    overrides = {**OVERRIDES, "plant.dead_zone_schedule": "step 7 +0.6; ramp 9 14 -0.2"}
    reference = simulate(load_config([PHYSICAL, TWIN], **overrides))
    plain = simulate(load_config([PHYSICAL, TWIN], **OVERRIDES))
    assert reference.extra["path"] == "compiled" and not np.array_equal(reference["theta"], plain["theta"])
    g = module_graph(overrides, param_files=(PHYSICAL, TWIN), mode="lockstep")
    reason = g.run(timeout=600, stall_s=60)
    run = g.stop()
    assert reason == "done", (reason, run.observed.counts, g.log_tails())
    seen = run.observed
    for name in ("theta", "u", "delta", "delta_hat", "cost", "gradient"):
        assert np.array_equal(seen.series(name)[:reference.steps], reference[name]), name
