"""The lockstep graph reproduces the offline simulator bit for bit (same objects, same order),
as three processes and composed in one (graph_container), with and without intra-process comms.

One graph run per variant (module scope) is read by every test here.
"""

import numpy as np
import pytest

from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL

pytestmark = pytest.mark.graph

# 3000 steps; ES from 10 s, so the run covers the ES start and 20 s of adaptation.
OVERRIDES = {"simulation.t_end": 30.0, "extremum_seeker.start_time": 10.0}


#: graph keywords and parameters beyond OVERRIDES: processes; composed (Fast DDS's intra-process
#: path); composed with intra-process comms (messages as Python objects between the nodes; this
#: observer reads every topic over DDS); the Kalman filter fed the compensator's dead-zone model
VARIANTS = {"processes": ({}, {}), "composed": ({"compose": True}, {}),
            "intra-process": ({"compose": True, "intra_process": True}, {}),
            "compensator-model": ({}, {"controller.kalman_input": "compensator_model"})}


@pytest.fixture(scope="module", params=list(VARIANTS), ids=list(VARIANTS))
def variant(request):
    return VARIANTS[request.param]


@pytest.fixture(scope="module")
def reference(variant):
    return simulate(load_config([PHYSICAL], **OVERRIDES, **variant[1]))


@pytest.fixture(scope="module")
def run(module_graph, variant):
    graph_keywords, parameters = variant
    g = module_graph({**OVERRIDES, **parameters}, mode="lockstep", **graph_keywords)
    reason = g.run(timeout=600, stall_s=60)
    result = g.stop()
    assert reason == "done", (reason, result.observed.counts, g.log_tails())
    return result


def test_lockstep_graph_exits_0_with_one_message_per_step_and_no_gaps(run, reference):
    steps = reference.steps
    seen = run.observed
    assert run.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, (run.killed, run.logs)
    for topic in ("/clock", "/theta", "/measurement", "/delta_hat", "/cost", "/gradient"):
        assert seen.counts[topic] == steps, topic
    # u(N) and δ(N) answer the last step; the plant (done) no longer applies u(N).
    assert seen.counts["/u"] == seen.counts["/delta"] == steps + 1
    assert all(gaps == 0 for gaps in seen.sequence_gaps.values()), seen.sequence_gaps
    assert f"experiment complete after {steps} steps" in run.logs["plant"]
    assert "Traceback" not in "".join(run.logs.values())


def test_lockstep_graph_gives_bit_identical_theta_u_delta_delta_hat_cost_gradient_to_simulate(run, reference):
    seen = run.observed
    for name in ("theta", "u", "delta", "delta_hat", "cost", "gradient"):
        assert np.array_equal(seen.series(name)[:reference.steps], reference[name]), name


def test_lockstep_measurements_are_stamped_k_ts(run, reference):
    stamps = run.observed.measurement_stamps_ns
    assert np.array_equal(stamps, np.arange(reference.steps) * 10_000_000)   # t_k = k Ts


def test_lockstep_seeker_starts_at_the_es_start_and_adapts(run, reference):
    start = reference.config.seeker.start_step
    delta_hat = run.observed.series("delta_hat")
    assert 0 < start < reference.steps
    assert np.all(delta_hat[:start] == delta_hat[0]) and delta_hat[start - 1] == 0.0
    assert delta_hat[-1] > 0.1                                             # it adapted
