"""The lockstep graph reproduces the offline simulator bit for bit (same objects, same order)."""

import numpy as np

from deadzone_es_ros.io.parameter_files import load_config
from deadzone_es_ros.core.simulation import simulate
from tests.paths import PHYSICAL

# ES from 200 s (physical.yaml); 260 s covers the start and more than three dither periods.
OVERRIDES = {"simulation.t_end": 260.0}


def test_lockstep_graph_gives_bit_identical_theta_u_delta_hat_to_simulate(graph):
    reference = simulate(load_config([PHYSICAL], **OVERRIDES))
    steps = reference.steps
    g = graph(OVERRIDES, mode="lockstep")
    assert g.run(timeout=400) == "done"
    result = g.stop()
    seen = result.observed

    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, (result.killed, result.logs)
    for topic in ("/theta", "/measurement", "/delta_hat", "/cost", "/gradient"):
        assert seen.counts[topic] == steps, topic
    # u(N) and δ(N) answer the last step; the plant (done) no longer applies u(N).
    assert seen.counts["/u"] == seen.counts["/delta"] == steps + 1
    for name in ("theta", "u", "delta", "delta_hat", "cost", "gradient"):
        assert np.array_equal(seen.series(name)[:steps], reference[name]), name
    assert np.array_equal(seen.measurement_stamps_ns, np.arange(steps) * 10_000_000)   # t_k = k Ts
    start = reference.config.seeker.start_step
    assert seen.series("delta_hat")[start - 1] == 0.0 and seen.series("delta_hat")[-1] > 0.1  # it adapted
    assert all(gaps == 0 for gaps in seen.sequence_gaps.values())
    assert "experiment complete after 26000 steps" in result.logs["plant"]
