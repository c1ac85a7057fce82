"""Non-finite samples injected on /u, /theta, /measurement and /delta never reach u or δ̂."""

import numpy as np
import pytest

from tests.paths import wait_for

pytestmark = pytest.mark.graph

COUNT = 5


def _inject(graph, topic, make, readers=2):
    """Publish COUNT samples on ``topic`` once the node and the observer (``readers``) match."""
    from deadzone_es_ros.core.topology import BY_NAME
    from deadzone_es_ros.ros.message_types import message_class
    from deadzone_es_ros.ros.qos import topic_qos

    publisher = graph.observer.node.create_publisher(message_class(BY_NAME[topic].type), topic, topic_qos(topic))
    wait_for(lambda: publisher.get_subscription_count() >= readers, what=f"injector on {topic} matched")
    for _ in range(COUNT):
        publisher.publish(make())


def _non_finite(values):
    return int(np.count_nonzero(~np.isfinite(values)))


def test_nan_on_every_input_is_rejected_logged_and_never_reaches_u_or_delta_hat(graph):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    g = graph({"simulation.t_end": 1000.0, "extremum_seeker.start_time": 0.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/delta_hat") >= 20, what="the loop running (20 δ̂)")
    nan = float("nan")
    _inject(g, "/u", lambda: Float64(data=nan))
    _inject(g, "/theta", lambda: Float64(data=float("inf")))
    _inject(g, "/delta", lambda: Float64(data=nan))
    _inject(g, "/measurement", lambda: JointState(name=["phi", "theta_dot", "u_applied"], position=[nan, 0.0, 0.0]))
    rejections = {"plant": "/u: rejected non-finite or implausible sample",
                  "extremum_seeker": "/theta: rejected non-finite or implausible sample",
                  "controller": ("/delta: rejected non-finite or implausible sample", "/measurement: rejected non-finite or implausible sample")}

    def all_rejected():
        logs = {name: g.log_text(name) for name in rejections}
        return all(all(line in logs[name] for line in ((lines,) if isinstance(lines, str) else lines))
                   for name, lines in rejections.items())

    wait_for(all_rejected, what="every node logging its rejection")
    # the observer has the injected samples too; then the loop ran on after them
    snap = lambda: g.observer.snapshot().values  # noqa: E731
    wait_for(lambda: _non_finite(snap()["u"]) >= COUNT and _non_finite(snap()["theta"]) >= COUNT
             and _non_finite(snap()["delta"]) >= COUNT, what="the observer receiving the injected samples")
    after = g.observer.count("/delta_hat")
    wait_for(lambda: g.observer.count("/delta_hat") >= after + 20, what="20 more steps after the injection")
    result = g.stop()
    seen = result.observed

    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, (result.killed, result.logs)
    assert _non_finite(seen.series("u")) == COUNT          # only the test's own NaNs on /u
    assert _non_finite(seen.series("theta")) == COUNT      # the test's own infs on /theta
    assert _non_finite(seen.series("delta")) == COUNT      # the test's own
    assert np.all(np.isfinite(seen.series("delta_hat")))
    assert np.all(np.isfinite(seen.series("cost")))
    assert "Traceback" not in "".join(result.logs.values())
