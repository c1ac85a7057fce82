"""Bad samples on the graph's inputs: non-finite or implausible values from an input's only
publisher are rejected and never reach u or δ̂; a second publisher on an input (a stray node,
``ros2 topic pub``) is refused in real time while the one followed stays valid and on time, and
can never shift the lockstep step count."""

import numpy as np
import pytest

from tests.paths import PHYSICAL, wait_for

pytestmark = pytest.mark.graph


def _publisher(graph, topic, readers=1):
    from deadzone_es_ros.core.topology import BY_NAME
    from deadzone_es_ros.ros.message_types import message_class
    from deadzone_es_ros.ros.qos import topic_qos

    publisher = graph.observer.node.create_publisher(message_class(BY_NAME[topic].type), topic, topic_qos(topic))
    wait_for(lambda: publisher.get_subscription_count() >= readers, what=f"test publisher on {topic} matched")
    return publisher


class _Stray:
    """A second publisher on ``topic`` in a node of its own (its own context, nobody spins it, so
    it can be destroyed while the observer's executor runs)."""

    def __init__(self, graph, topic, readers):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from deadzone_es_ros.core.topology import BY_NAME
        from deadzone_es_ros.ros.message_types import message_class
        from deadzone_es_ros.ros.qos import topic_qos

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=graph.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("stray_publisher", context=self.context, start_parameter_services=False)
        self.publisher = self.node.create_publisher(message_class(BY_NAME[topic].type), topic, topic_qos(topic))
        wait_for(lambda: self.publisher.get_subscription_count() >= readers, what=f"stray publisher on {topic}")

    def close(self):
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _logged(graph, node, text):
    wait_for(lambda: text in graph.log_text(node), what=f"{node} logging {text!r}")


def _stream_until(graph, node, text, *publishers_and_values):
    """Publish (publisher, value) pairs every poll until ``node`` logs ``text``: the real-time
    plant reads /u best effort, so a u sent before its reader has matched the writer is not
    delivered, and a command is a stream."""
    from std_msgs.msg import Float64

    def logged():
        for publisher, value in publishers_and_values:
            publisher.publish(Float64(data=value))
        return text in graph.log_text(node)
    wait_for(logged, what=f"{node} logging {text!r}", poll=0.05)


def test_non_finite_and_implausible_theta_is_rejected_and_delta_hat_stays_finite(graph):
    from std_msgs.msg import Float64

    g = graph({"extremum_seeker.start_time": 0.0}, mode="realtime", nodes=("extremum_seeker",), observers=0)
    theta = _publisher(g, "/theta")
    for k, value in enumerate([0.05] * 10 + [float("inf"), float("nan"), 1e308] + [0.05] * 10):
        before = g.observer.count("/delta_hat")
        theta.publish(Float64(data=value))
        wait_for(lambda: g.observer.count("/delta_hat") > before, what=f"the answer to θ #{k}")
    _logged(g, "extremum_seeker", "/theta: rejected non-finite or implausible sample")
    result = g.stop()
    for name in ("delta", "delta_hat", "cost", "gradient"):
        assert np.all(np.isfinite(result.observed.series(name))), name
    assert result.exit_codes == {"extremum_seeker": 0}


def test_nan_u_is_rejected_and_the_plant_steps_on_the_last_valid_u(graph):
    from std_msgs.msg import Float64

    g = graph({"simulation.t_end": 1000.0}, mode="realtime", nodes=("plant",), observers=0)
    u = _publisher(g, "/u")
    _stream_until(g, "plant", "first u received", (u, 0.5))     # the plant's reader has matched
    wait_for(lambda: g.observer.count("/theta") >= 10, what="the plant stepping")
    for _ in range(5):
        u.publish(Float64(data=float("nan")))
    _logged(g, "plant", "/u: rejected non-finite or implausible sample")
    count = g.observer.count("/theta")
    wait_for(lambda: g.observer.count("/theta") >= count + 20, what="20 more plant steps")
    result = g.stop()
    assert np.all(np.isfinite(result.observed.series("theta")))
    assert result.exit_codes == {"plant": 0} and result.reports["plant"]["rejected_u"] == 5


def test_nan_delta_and_measurement_are_rejected_and_u_stays_finite(graph):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    g = graph({}, mode="realtime", nodes=("controller",), observers=0)
    delta, measurement = _publisher(g, "/delta"), _publisher(g, "/measurement")
    delta.publish(Float64(data=1.0))
    wait_for(lambda: g.observer.count("/u") >= 1, what="u(0)")
    delta.publish(Float64(data=float("nan")))
    for k in range(20):
        value = float("nan") if k == 5 else 0.01
        before = g.observer.count("/u")
        measurement.publish(JointState(name=["phi", "theta_dot", "u_applied"], position=[value, 0.0, 0.0]))
        wait_for(lambda: g.observer.count("/u") > before, what=f"u answering measurement #{k}")
    _logged(g, "controller", "/delta: rejected non-finite or implausible sample")
    _logged(g, "controller", "/measurement: rejected non-finite or implausible sample")
    result = g.stop()
    assert np.all(np.isfinite(result.observed.series("u"))) and result.exit_codes == {"controller": 0}


def test_a_second_publisher_on_u_is_refused_and_the_followed_one_still_applied(graph):
    """The plant alone at rest (x(0) = 0, u inside the dead-zone: θ stays 0 whatever it applies)."""
    g = graph({"simulation.t_end": 1000.0, "physical.initial_state": [0.0, 0.0, 0.0, 0.0]},
              mode="realtime", nodes=("plant",), observers=0)
    u = _publisher(g, "/u")
    _stream_until(g, "plant", "first u received", (u, 0.5))     # the plant's reader has matched
    wait_for(lambda: g.observer.count("/theta") >= 10, what="the plant stepping")
    stray = _Stray(g, "/u", readers=2)            # the plant and the observer
    # both publishers go on (1.0 is inside the dead-zone too: θ stays 0 whatever is applied)
    _stream_until(g, "plant", "/u: another publisher (", (stray.publisher, 1.0), (u, 0.5))
    stray.close()
    result = g.stop()
    assert result.exit_codes == {"plant": 0}, result.logs
    assert result.reports["plant"]["refused_u"] >= 1
    assert "input refused" not in result.logs["plant"]             # (its u is no stream: the watchdog may trip)
    assert np.all(result.observed.series("theta") == 0.0)


def test_a_stray_u_publisher_for_1_s_never_tips_the_balancing_robot(graph):
    """Issue 21.3: a second process publishes NaN and valid values on /u for 1 s while the robot
    balances in real time. The plant keeps following the controller, refuses the stray's
    messages (counted, the newcomer named once) and the robot never reaches the tilt limit."""
    import time

    from std_msgs.msg import Float64

    # a watchdog of 1 s: a loaded host may stall the controller for more than the default 0.1 s,
    # and that motor-off is not what this test is about
    g = graph({"simulation.t_end": 1000.0, "command_timeout": 1.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 200, timeout=120, what="the robot balancing for 200 steps")
    stray = _Stray(g, "/u", readers=2)            # the plant and the observer
    sent, until = 0, time.monotonic() + 1.0
    while time.monotonic() < until:               # the stray process stays alive 1 s
        stray.publisher.publish(Float64(data=float("nan") if sent % 2 else 2.0))
        sent += 1
        time.sleep(0.01)
    stray.close()
    count = g.observer.count("/theta")
    wait_for(lambda: g.observer.count("/theta") >= count + 200 or g.processes["plant"].poll() is not None,
             timeout=120, what="200 more steps after the stray one is gone")
    result = g.stop()
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, g.log_tails()
    theta = result.observed.series("theta")
    assert np.max(np.abs(theta)) < 1.0                 # tilt_limit (physical.yaml's default)
    plant = result.reports["plant"]
    assert plant["refused_u"] >= 1 and plant["watchdog_trips"] == 0, plant
    said = [line for line in result.logs["plant"].splitlines() if "another publisher" in line]
    assert len(said) == 1 and "stray_publisher" in said[0], said
    assert "input refused" not in result.logs["plant"]
    print(f"stray /u for 1 s: {sent} sent, {plant['refused_u']} refused, {plant['rejected_u']} rejected as NaN, "
          f"max |theta| {np.max(np.abs(theta)):.4f} rad, watchdog trips {plant['watchdog_trips']}")   # docs/faults.md


def test_a_stray_u_never_shifts_the_lockstep_step_count(graph):
    from std_msgs.msg import Float64

    from deadzone_es_ros.core.simulation import simulate
    from deadzone_es_ros.io.parameter_files import load_config

    overrides = {"simulation.t_end": 20.0, "extremum_seeker.start_time": 5.0}
    g = graph(overrides, mode="lockstep")
    stray = _Stray(g, "/u", readers=2)
    wait_for(lambda: g.observer.count("/theta") >= 100, what="100 lockstep steps")
    stray.publisher.publish(Float64(data=float("nan")))
    stray.publisher.publish(Float64(data=3.0))
    reason = g.run(timeout=600, stall_s=60)
    result = g.stop()
    stray.close()
    assert reason == "done", (reason, g.log_tails())
    _ = [line for line in result.logs["plant"].splitlines() if "not the next of the loop" in line]
    assert _, result.logs["plant"]
    reference = simulate(load_config([PHYSICAL], **overrides))
    for name in ("theta", "delta_hat"):
        assert np.array_equal(result.observed.series(name)[:reference.steps], reference[name]), name
