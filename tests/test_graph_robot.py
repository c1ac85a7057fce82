"""The real-time loop survives what robots do: a stalled plant skips (never replays) the steps it
missed; a plant whose controller is gone hands the robot to its fallback stabiliser until a
restarted controller rejoins (plant.on_command_loss: fallback), or turns its motor off
(motor_off)."""

import os
import signal

import pytest

from tests.paths import wait_for

pytestmark = pytest.mark.graph


def test_a_stalled_plant_skips_the_missed_steps_and_keeps_balancing(graph):
    # a 1 s watchdog: the controller of a loaded host may itself stall past the default 0.1 s
    g = graph({"simulation.t_end": 1000.0, "command_timeout": 1.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    plant = g.processes["plant"]
    os.kill(plant.pid, signal.SIGSTOP)
    try:
        # a 2 s pause is the stall itself, not a wait for an event
        wait_for(lambda: os.path.exists(f"/proc/{plant.pid}/stat")
                 and open(f"/proc/{plant.pid}/stat").read().split(") ")[1][0] == "T", what="the plant stopped")
        import time
        time.sleep(2.0)
    finally:
        os.kill(plant.pid, signal.SIGCONT)
    wait_for(lambda: "skipped to now" in g.log_text("plant"), what="the plant reporting the stall")
    after = g.observer.count("/theta")
    wait_for(lambda: g.observer.count("/theta") >= after + 100, what="100 steps after the stall")
    assert plant.poll() is None, g.log_tails(["plant"])          # still balancing: no tilt stop
    assert "tilt limit exceeded" not in g.log_text("plant")
    result = g.stop()
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, result.logs
    assert result.reports["plant"]["missed_steps"] >= 100
    # the plant's own 2 s pause is no silence of the controller: the 1 s watchdog never tripped (it
    # once did, and the motor stayed off until the first u came back, which a loaded host took
    # longer than the 0.35 s this robot needs to fall)
    assert result.reports["plant"]["watchdog_trips"] == 0, g.log_tails(["plant"])


def test_the_plant_turns_its_motor_off_when_the_controller_is_gone(graph):
    g = graph({"simulation.t_end": 1000.0, "tilt_limit": 10.0, "plant.on_command_loss": "motor_off"}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    os.killpg(g.processes["controller"].pid, signal.SIGKILL)
    wait_for(lambda: "motor off (u = 0) until u returns" in g.log_text("plant"), what="the watchdog tripping")
    result = g.stop()
    assert result.reports["plant"]["watchdog_trips"] == 1
    assert result.exit_codes["plant"] in (0, 3)        # motor off: the simulated robot may fall (tilt stop)


def test_a_sigkilled_controller_restarted_at_once_rejoins_while_the_fallback_holds_the_robot(graph):
    # the thesis's tilt_limit (1 rad) and watchdog (0.1 s): the robot must not reach it while the
    # new controller process starts (seconds of imports and discovery on a loaded host)
    g = graph({"simulation.t_end": 1000.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    wait_for(lambda: "first u received" in g.log_text("plant"), what="the loop closed")
    g.restart("controller")                      # SIGKILL, reaped, the same command again
    wait_for(lambda: "fallback stabiliser in charge" in g.log_text("plant"), timeout=120,
             what="the plant's fallback taking over")
    wait_for(lambda: "u is back" in g.log_text("plant").split("fallback stabiliser in charge", 1)[1], timeout=180,
             what="the restarted controller's u applied again")
    after = g.observer.count("/theta")
    wait_for(lambda: g.observer.count("/theta") >= after + 100, timeout=120, what="100 steps after the rejoin")
    assert g.processes["plant"].poll() is None, g.log_tails(["plant"])
    result = g.stop()
    assert result.exit_codes["plant"] == 0, result.logs["plant"]           # never the tilt status 3
    assert "tilt limit exceeded" not in result.logs["plant"]
    report = result.reports["plant"]
    assert report["fallback_takeovers"] >= 1 and report["fallback_ticks"] > 0
    assert result.exit_codes["controller"] == 0, result.logs["controller"]


class _EarlyMonitor:
    """Subscriptions on graph topics made before the graph starts (like ``deadzone-es monitor
    echo /delta`` left running): its own context, nobody spins it."""

    def __init__(self, domain_id, topics):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from deadzone_es_ros.core.topology import BY_NAME
        from deadzone_es_ros.ros.message_types import message_class
        from deadzone_es_ros.ros.qos import topic_qos

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("early_monitor", context=self.context, start_parameter_services=False)
        # two subscriptions per topic: enough to stand in, by count alone, for every graph reader
        self.subscriptions = [self.node.create_subscription(message_class(BY_NAME[t].type), t, lambda m: None,
                                                            topic_qos(t)) for t in topics for _ in range(2)]

    def close(self):
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def test_a_monitor_started_before_a_lockstep_graph_changes_nothing(graph):
    from deadzone_es_ros.core.simulation import simulate
    from deadzone_es_ros.io.parameter_files import load_config
    from deadzone_es_ros.ros.orchestration.graph import default_domain_id
    from tests.paths import PHYSICAL

    import numpy as np

    overrides = {"simulation.t_end": 5.0, "extremum_seeker.start_time": 1.0}
    monitor = _EarlyMonitor(default_domain_id(), ["/delta", "/u", "/theta", "/measurement", "/clock"])
    try:
        g = graph(overrides, mode="lockstep")
        reason = g.run(timeout=600, stall_s=60)
        result = g.stop()
    finally:
        monitor.close()
    assert reason == "done", (reason, g.log_tails())
    reference = simulate(load_config([PHYSICAL], **overrides))
    assert np.array_equal(result.observed.series("delta_hat")[:reference.steps], reference["delta_hat"])


@pytest.mark.parametrize("node", ["plant", "controller"])
def test_a_crashed_node_restarted_rejoins_the_running_real_time_loop(graph, node):
    g = graph({"simulation.t_end": 1000.0, "tilt_limit": 10.0, "physical.initial_state": [0.0, 0.0, 0.0, 0.0]},
              mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    g.restart(node)
    count = {t: g.observer.count(t) for t in ("/theta", "/u")}       # the new process must carry the loop on
    wait_for(lambda: all(g.observer.count(t) >= count[t] + 30 for t in count), timeout=60,
             what=f"the loop closed again through the restarted {node}")
    result = g.stop()
    assert result.exit_codes[node] == 0 and result.exit_codes["plant"] == 0, result.logs


def test_a_stalled_controller_takes_its_backlog_and_answers_only_the_newest_measurement(graph):
    """SIGSTOP of the controller for 0.2 s (20 periods): once it runs again, the measurements
    queued meanwhile update its estimate in order, and only the newest is answered. Answering each
    in turn had sent the plant a burst of u computed for states up to the stall's length old."""
    g = graph({"simulation.t_end": 1000.0, "command_timeout": 1.0, "tilt_limit": 10.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    controller = g.processes["controller"]
    os.kill(controller.pid, signal.SIGSTOP)
    try:
        wait_for(lambda: open(f"/proc/{controller.pid}/stat").read().split(") ")[1][0] == "T",
                 what="the controller stopped")
        before = g.observer.count("/theta")
        # 20 periods published meanwhile: an event (the plant's own count), not a duration
        wait_for(lambda: g.observer.count("/theta") >= before + 20 or g.processes["plant"].poll() is not None,
                 what="20 measurements while the controller is stopped")
    finally:
        os.kill(controller.pid, signal.SIGCONT)
    after = g.observer.count("/theta")
    wait_for(lambda: g.observer.count("/theta") >= after + 50 or g.processes["plant"].poll() is not None,
             what="50 steps after the stall (or the plant's tilt stop)")
    result = g.stop()
    plant, answered = result.reports["plant"], result.reports["controller"]
    assert answered["backlog_skipped"] >= 15, (answered, g.log_tails(["controller"]))
    assert answered["published_u"] <= plant["ticks"] - 15 + 1, (answered["published_u"], plant["ticks"])
    assert "Traceback" not in "".join(result.logs.values())
