"""Non-finite samples injected on /u, /theta, /measurement and /delta never reach u or δ̂."""

import time

import numpy as np


def _inject(graph, topic, msg_type, make, count=5):
    publisher = graph.observer.node.create_publisher(msg_type, topic, 100)
    deadline = time.monotonic() + 10
    while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:   # node + observer
        time.sleep(0.05)
    assert publisher.get_subscription_count() >= 2, f"injector on {topic} not matched within 10 s"
    for _ in range(count):
        publisher.publish(make())
        time.sleep(0.03)
    return count


def test_nan_on_every_input_is_rejected_logged_and_never_reaches_u_or_delta_hat(graph):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    g = graph({"simulation.t_end": 1000.0, "extremum_seeker.start_time": 0.0}, mode="realtime")
    g.run(wall_duration=1.0)
    nan = float("nan")
    injected_u = _inject(g, "/u", Float64, lambda: Float64(data=nan))
    _inject(g, "/theta", Float64, lambda: Float64(data=float("inf")))
    _inject(g, "/delta", Float64, lambda: Float64(data=nan))
    _inject(g, "/measurement", JointState,
            lambda: JointState(name=["phi", "theta_dot", "u_applied"], position=[nan, 0.0, 0.0]))
    g.run(wall_duration=1.0)
    result = g.stop()
    seen = result.observed

    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, (result.killed, result.logs)
    u = seen.series("u")
    assert np.count_nonzero(~np.isfinite(u)) == injected_u      # only the test's own NaNs on /u
    theta = seen.series("theta")
    assert np.count_nonzero(~np.isfinite(theta)) == 5           # the test's own infs on /theta
    assert np.all(np.isfinite(seen.series("delta_hat")))
    assert np.all(np.isfinite(seen.series("cost")))
    assert np.count_nonzero(~np.isfinite(seen.series("delta"))) == 5   # the test's own
    assert "/u: rejected non-finite sample" in result.logs["plant"]
    assert "/theta: rejected non-finite sample" in result.logs["extremum_seeker"]
    assert "/delta: rejected non-finite sample" in result.logs["controller"]
    assert "/measurement: rejected non-finite sample" in result.logs["controller"]
    assert "Traceback" not in "".join(result.logs.values())
