"""The extremum seeker node alone, fed θ by the test: stale-θ freeze and the enable/reset
services. One seeker (module scope) serves every test; the test feeds θ one sample at a time,
each once the answer to the previous one is observed, so nothing depends on the host's speed
(except the deliberate silence, which ends on the node's own "adaptation frozen" line)."""

import numpy as np
import pytest

from tests.paths import DEADLINE_S, wait_for

pytestmark = pytest.mark.graph

SEEKER = {"extremum_seeker.start_time": 0.0, "extremum_seeker.gain": 500.0,
          "extremum_seeker.period": 20, "extremum_seeker.cost_window": 10,
          "extremum_seeker.phase": 0, "extremum_seeker.delta_hat_initial": 1.0,
          # θ silent for 1 s freezes adaptation: far above a feeding round trip on a loaded host
          "extremum_seeker.stale_periods": 100}


class Feeder:
    def __init__(self, graph):
        from std_msgs.msg import Float64

        from deadzone_es_ros.ros.qos import topic_qos

        self.graph, self.Float64, self.k = graph, Float64, 0
        self.pub = graph.observer.node.create_publisher(Float64, "/theta", topic_qos("/theta"))
        wait_for(lambda: self.pub.get_subscription_count() >= 1, what="test /theta publisher matched")

    def __call__(self, samples, value=0.05):
        """Publish ``samples`` θ values, each after the seeker's answer to the previous one."""
        observer = self.graph.observer
        for _ in range(samples):
            n = observer.count("/delta_hat")
            self.pub.publish(self.Float64(data=value * np.cos(2 * np.pi * self.k / 50)))
            self.k += 1
            wait_for(lambda: observer.count("/delta_hat") > n, what=f"the seeker's answer to θ #{self.k}")


def _call(graph, srv_type, name, request):
    client = graph.observer.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=DEADLINE_S)
    future = client.call_async(request)
    wait_for(future.done, what=f"reply of {name}")
    return future.result()


@pytest.fixture(scope="module")
def seeker(module_graph):
    g = module_graph(SEEKER, mode="realtime", nodes=("extremum_seeker",), observers=0)
    return g, Feeder(g)


def test_stale_theta_freezes_delta_hat_and_adaptation_resumes_when_theta_returns(seeker):
    g, feed = seeker
    feed(60)
    before = g.observer.count("/delta_hat")
    held = g.observer.latest("delta_hat")
    frozen = g.log_text("extremum_seeker").count("adaptation frozen")
    wait_for(lambda: g.log_text("extremum_seeker").count("adaptation frozen") > frozen,
             what="'adaptation frozen' after θ fell silent")
    assert g.observer.count("/delta_hat") == before and g.observer.latest("delta_hat") == held
    resumed = g.log_text("extremum_seeker").count("adaptation resumed")
    feed(60)
    wait_for(lambda: g.log_text("extremum_seeker").count("adaptation resumed") > resumed,
             what="'adaptation resumed' once θ returned")
    after = g.observer.snapshot().values["delta_hat"][before:]
    window = SEEKER["extremum_seeker.cost_window"]
    assert np.all(after[:window] == held)             # frozen until N fresh samples refilled the cost window
    assert len(after) == 60 and np.any(after[window:] != held)  # then adapting again


def test_enable_false_holds_delta_hat_with_delta_equal_and_reset_returns_to_initial(seeker):
    from std_srvs.srv import SetBool, Trigger

    g, feed = seeker
    try:
        feed(60)
        assert g.observer.latest("delta_hat") != 1.0      # it moved
        assert _call(g, SetBool, "/extremum_seeker/enable", SetBool.Request(data=False)).success
        n = g.observer.count("/delta_hat")
        feed(50)
        values = g.observer.snapshot().values
        dh, d = values["delta_hat"][n:], values["delta"][n + 1:]      # δ(0) precedes the answers
        assert len(dh) == 50 and np.all(dh == dh[0])      # held
        assert np.all(d[:len(dh)] == dh[0])               # no dither: δ = δ̂
        reply = _call(g, Trigger, "/extremum_seeker/reset", Trigger.Request())
        assert reply.success and "1" in reply.message
        n = g.observer.count("/delta_hat")
        feed(30)
        assert np.all(g.observer.snapshot().values["delta_hat"][n:] == 1.0)   # δ̂(0), still disabled
    finally:                                              # leave the shared seeker adapting
        _call(g, SetBool, "/extremum_seeker/enable", SetBool.Request(data=True))


def test_running_node_refuses_set_parameters_on_its_read_only_parameters(seeker):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    g, _ = seeker
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)
    request = SetParameters.Request(parameters=[Parameter(name="extremum_seeker.amplitude", value=value)])
    reply = _call(g, SetParameters, "/extremum_seeker/set_parameters", request)
    assert not reply.results[0].successful
    assert "read-only" in reply.results[0].reason or "amplitude" in reply.results[0].reason
    assert g.processes["extremum_seeker"].poll() is None
