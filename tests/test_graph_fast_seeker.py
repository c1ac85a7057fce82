"""config/fast.yaml through the lockstep graph: the secant estimator (hold-and-measure with an
auto-tuned period) gives the offline simulator's numbers bit for bit and converges in seconds."""

import numpy as np
import pytest

from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL, ROOT

pytestmark = pytest.mark.graph

FAST = f"{ROOT}/config/fast.yaml"
# ES from 20 s (fast.yaml), 15 s of seeking: 3500 steps.
OVERRIDES = {"simulation.t_end": 35.0, "extremum_seeker.delta_hat_initial": 4.0}


def test_fast_yaml_in_the_lockstep_graph_is_bit_identical_to_offline_and_converges(module_graph):
    reference = simulate(load_config([PHYSICAL, FAST], **OVERRIDES))
    g = module_graph(OVERRIDES, param_files=(PHYSICAL, FAST), mode="lockstep")
    reason = g.run(timeout=600, stall_s=60)
    result = g.stop()
    assert reason == "done", (reason, result.observed.counts, g.log_tails())
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, result.logs
    for name in ("theta", "u", "delta", "delta_hat", "cost", "gradient"):
        assert np.array_equal(result.observed.series(name)[:reference.steps], reference[name]), name
    start = reference.config.seeker.start_step
    delta_hat = reference["delta_hat"]
    inside = np.abs(delta_hat - 2.0) <= 0.1
    assert inside[-1] and reference.config.seeker.estimator == "secant"
    settled = start + int(np.flatnonzero(~inside[start:])[-1]) + 1
    assert (settled - start) * reference.config.sample_time <= 15.0
