"""The extremum seeker node alone, fed θ by the test: stale-θ freeze and the enable/reset services."""

import time

import numpy as np


def _publisher(graph):
    from std_msgs.msg import Float64
    pub = graph.observer.node.create_publisher(Float64, "/theta", 100)
    deadline = time.monotonic() + 10
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert pub.get_subscription_count() >= 1, "test /theta publisher not matched within 10 s"
    return pub, Float64


def _feed(graph, pub, msg_type, seconds, period=0.01, value=0.05):
    end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < end:
        pub.publish(msg_type(data=value * np.cos(2 * np.pi * k / 50)))
        k += 1
        time.sleep(period)


def _call(graph, srv_type, name, request):
    client = graph.observer.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=10)
    future = client.call_async(request)
    deadline = time.monotonic() + 10
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    return future.result()


SEEKER = {"extremum_seeker.start_time": 0.0, "extremum_seeker.gain": 500.0,
          "extremum_seeker.period": 20, "extremum_seeker.cost_window": 10,
          "extremum_seeker.phase": 0, "extremum_seeker.delta_hat_initial": 1.0}


def test_stale_theta_freezes_delta_hat_and_adaptation_resumes_when_theta_returns(graph):
    g = graph(SEEKER, mode="realtime", nodes=("extremum_seeker",), observers=0)
    pub, msg_type = _publisher(g)
    _feed(g, pub, msg_type, 1.0)
    g.observer.drain(quiet_s=0.1, timeout_s=2.0)      # the answers to the last θ are in
    before = g.observer.count("/delta_hat")
    held = g.observer.latest("delta_hat")
    time.sleep(0.5)                                   # > stale_periods (20) x Ts = 0.2 s of silence
    assert g.observer.count("/delta_hat") == before and g.observer.latest("delta_hat") == held
    _feed(g, pub, msg_type, 1.0)
    result = g.stop()
    log = result.logs["extremum_seeker"]
    assert "adaptation frozen" in log and "adaptation resumed" in log
    after = result.observed.series("delta_hat")[before:]
    window = SEEKER["extremum_seeker.cost_window"]
    assert np.all(after[:window] == held)             # frozen until N fresh samples refilled the cost window
    assert len(after) > 50 and np.any(after[window:] != held)  # then adapting again


def test_enable_false_holds_delta_hat_with_delta_equal_and_reset_returns_to_initial(graph):
    from std_srvs.srv import SetBool, Trigger

    g = graph(SEEKER, mode="realtime", nodes=("extremum_seeker",), observers=0)
    pub, msg_type = _publisher(g)
    _feed(g, pub, msg_type, 1.0)
    assert g.observer.latest("delta_hat") != 1.0      # it moved
    assert _call(g, SetBool, "/extremum_seeker/enable", SetBool.Request(data=False)).success
    n = g.observer.count("/delta_hat")
    _feed(g, pub, msg_type, 0.5)
    dh, d = g.observer.snapshot().values["delta_hat"][n + 1:], g.observer.snapshot().values["delta"][n + 2:]
    assert len(dh) > 10 and np.all(dh == dh[0])       # held
    assert np.all(d[:len(dh)] == dh[0])               # no dither: δ = δ̂
    reply = _call(g, Trigger, "/extremum_seeker/reset", Trigger.Request())
    assert reply.success and "1" in reply.message
    n = g.observer.count("/delta_hat")
    _feed(g, pub, msg_type, 0.3)
    assert np.all(g.observer.snapshot().values["delta_hat"][n + 1:] == 1.0)   # δ̂(0), still disabled


def test_running_node_refuses_set_parameters_on_its_read_only_parameters(graph):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    g = graph(SEEKER, mode="realtime", nodes=("extremum_seeker",), observers=0)
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)
    request = SetParameters.Request(parameters=[Parameter(name="extremum_seeker.amplitude", value=value)])
    reply = _call(g, SetParameters, "/extremum_seeker/set_parameters", request)
    assert not reply.results[0].successful
    assert "read-only" in reply.results[0].reason or "amplitude" in reply.results[0].reason
