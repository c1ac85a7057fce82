"""The stamped command in a real-time graph (issue 21.8): a controller answering one measurement
behind makes the plant count late controls and warn, although each answer arrives inside the
period; a controller that sends plain /u only is followed as before. The plant runs alone at
rest (x(0) = 0, u inside the dead-zone: θ stays 0 whatever it applies); the controller is a
node of this test. Waits on events (log lines, message counts) with generous deadlines; no
wall-clock assertion."""

import pytest

from tests.background_node import BackgroundNode
from tests.paths import PHYSICAL, wait_for

pytestmark = pytest.mark.graph

#: inside the dead-zone: the plant at rest stays at rest
U_REST = 0.5
AT_REST = {"simulation.t_end": 1000.0, "physical.initial_state": [0.0, 0.0, 0.0, 0.0],
           "command_timeout": 10.0, "plant.late_window": 1.0, "plant.late_warn_fraction": 0.5,
           "plant.late_recover_fraction": 0.1}


class _BehindController(BackgroundNode):
    """On each /measurement, the answer to the one before it: u = U_REST on /u_stamped with the
    previous measurement's stamp, then on /u (``stamped``), or on /u alone. A node in its own
    context, spun on a thread of its own."""

    def __init__(self, graph, stamped: bool):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from deadzone_es_ros.ros.qos import topic_qos

        super().__init__("behind_controller", graph.domain_id, start_parameter_services=False)
        self.JointState, self.Float64 = JointState, Float64
        self.pub_stamped = (self.node.create_publisher(JointState, "/u_stamped", topic_qos("/u_stamped"))
                            if stamped else None)
        self.pub_u = self.node.create_publisher(Float64, "/u", topic_qos("/u"))
        self.previous = None
        self.answered = 0
        self.node.create_subscription(JointState, "/measurement", self.on_measurement, topic_qos("/measurement"))
        self.start()

    def on_measurement(self, msg):
        previous, self.previous = self.previous, msg.header.stamp
        if previous is None:
            return
        if self.pub_stamped is not None:
            answer = self.JointState(name=["u"], effort=[U_REST])
            answer.header.stamp = previous
            self.pub_stamped.publish(answer)
        self.pub_u.publish(self.Float64(data=U_REST))
        self.answered += 1


def _plant_with(graph, stamped: bool):
    """The plant alone, with the test's controller up before it starts (so its first ticks
    already find the controller's answers: none is late for the controller's start-up)."""
    from deadzone_es_ros.ros.orchestration.graph import Graph

    g = Graph([PHYSICAL], AT_REST, mode="realtime", nodes=("plant",), observers=0,
              log_dir=str(graph.base / f"graph{len(graph.graphs)}"), match_timeout=60.0)
    graph.graphs.append(g)             # stopped at teardown, its logs in a failure's report
    controller = _BehindController(g, stamped)
    try:
        g.start()
    except BaseException:
        controller.close()
        raise
    return g, controller


def test_a_controller_answering_one_measurement_behind_is_counted_late_and_warned(graph):
    g, controller = _plant_with(graph, stamped=True)
    try:
        plant = g.processes["plant"]
        wait_for(lambda: "falling behind" in g.log_text("plant") or plant.poll() is not None, timeout=240,
                 what="the plant warning that the loop falls behind")
        wait_for(lambda: controller.answered >= 120 or plant.poll() is not None, timeout=240,
                 what="120 answers, each to the measurement before the last")
        answered = controller.answered
    finally:
        controller.close()
    result = g.stop()
    assert result.exit_codes == {"plant": 0}, result.logs
    log = result.logs["plant"]
    assert "stamped commands (/u_stamped) arrive" in log
    warning = next(line for line in log.splitlines() if "falling behind" in line)
    assert "answered an older measurement than the last" in warning, warning
    report = result.reports["plant"]
    assert report["late_warnings"] >= 1 and report["stale_answers"] >= 50, report
    assert report["plain_u_ignored"] >= 50                       # /u repeated each stamped u: never applied twice
    print(f"one measurement behind, stamped: {answered} answers, {report['ticks']} ticks, "
          f"{report['late_controls']} late controls, {report['stale_answers']} stale answers, "
          f"latency p50 {report['control_latency_us']['p50']} us\n{warning}")       # docs/safety.md


def test_a_controller_of_plain_u_only_is_followed_as_before(graph):
    """The same controller, one measurement behind, on /u alone (an older controller, a user's
    own): no stamp to judge, so the plant keeps the arrival rule (and it looks on time)."""
    g, controller = _plant_with(graph, stamped=False)
    try:
        plant = g.processes["plant"]
        wait_for(lambda: "first u received" in g.log_text("plant") or plant.poll() is not None, timeout=240,
                 what="the plant closing the loop on plain /u")
        start = controller.answered
        wait_for(lambda: controller.answered >= start + 300 or plant.poll() is not None, timeout=240,
                 what="300 more answers on /u")
    finally:
        controller.close()
    result = g.stop()
    assert result.exit_codes == {"plant": 0}, result.logs
    report = result.reports["plant"]
    assert report["stale_answers"] == report["unmatched_answers"] == report["plain_u_ignored"] == 0, report
    assert "/u_stamped" not in result.logs["plant"]
    print(f"one measurement behind, plain /u: {controller.answered} answers, {report['ticks']} ticks, "
          f"{report['late_controls']} late controls, {report['late_warnings']} warnings, "
          f"latency p50 {report['control_latency_us']['p50']} us")       # docs/safety.md
