"""``deadzone-es monitor``: list, hz (wall and simulated time), echo and dashboard on a live publisher."""

import os
import re
import subprocess
import sys
import threading
import time

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
rclpy = pytest.importorskip("rclpy")

from deadzone_es_ros.cli.verbs.monitor import RateWindow, format_hz  # noqa: E402

from .paths import ROOT, ros_domain  # noqa: E402

DOMAIN = ros_domain(24)
DEADZONE_ES = os.path.join(os.path.dirname(sys.executable), "deadzone-es")
WALL_HZ = 200.0          # the publisher's wall rate; simulated time advances 10 ms per message (100 Hz)


class SimulatedPlantOutputs:
    """Publishes /clock(t_k) then /theta(θ = k) with t_k = k·10 ms, at WALL_HZ wall-clock rate."""

    def __init__(self):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("fake_plant", context=self.context)
        self.theta = self.node.create_publisher(Float64, "/theta", QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.clock = self.node.create_publisher(Clock, "/clock", QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.Clock, self.Float64 = Clock, Float64
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        start = time.monotonic()
        k = 0
        while not self._stop.is_set():
            tick = self.Clock()
            tick.clock.sec, tick.clock.nanosec = divmod(k * 10_000_000, 1_000_000_000)
            self.clock.publish(tick)
            self.theta.publish(self.Float64(data=float(k)))
            k += 1
            delay = start + k / WALL_HZ - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def close(self):
        self._stop.set()
        self.thread.join()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def monitors():
    """Run every monitor command at once against one publisher; returns {name: CompletedProcess}."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    commands = {
        "list": ["list", "--wait", "6"],
        "hz": ["hz", "/theta", "--duration", "6"],
        "hz_sim": ["hz", "/theta", "--use-sim-time", "--duration", "6"],
        "echo": ["echo", "/theta", "--count", "3", "--duration", "10"],
        "dashboard": ["dashboard", "--duration", "5", "--refresh", "1"],
    }
    publisher = SimulatedPlantOutputs()
    try:
        procs = {name: subprocess.Popen([DEADZONE_ES, "monitor", *args], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
                 for name, args in commands.items()}
        results = {}
        for name, proc in procs.items():
            out, err = proc.communicate(timeout=60)
            results[name] = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    finally:
        publisher.close()
    return results


def last_rate(text):
    rates = re.findall(r"average rate: ([0-9.]+)", text)
    assert rates, text
    return float(rates[-1])


def test_hz_reports_the_wall_rate_and_the_simulated_rate_with_use_sim_time(monitors):
    for name in ("hz", "hz_sim"):
        assert monitors[name].returncode == 0, monitors[name].stderr
        assert "Traceback" not in monitors[name].stderr
    assert last_rate(monitors["hz"].stdout) == pytest.approx(WALL_HZ, rel=0.1)
    assert last_rate(monitors["hz_sim"].stdout) == pytest.approx(100.0, rel=0.05)   # 10 ms of /clock per message
    last = monitors["hz"].stdout.strip().splitlines()[-1]
    assert re.search(r"min: [0-9.]+s max: [0-9.]+s std dev: [0-9.]+s window: \d+", last), last


def test_list_shows_topics_types_and_endpoint_counts(monitors):
    assert monitors["list"].returncode == 0, monitors["list"].stderr
    rows = {line.split()[0]: line.split() for line in monitors["list"].stdout.splitlines()[1:]}
    assert rows["/theta"][1] == "std_msgs/msg/Float64" and int(rows["/theta"][2]) == 1
    assert rows["/clock"][1] == "rosgraph_msgs/msg/Clock" and int(rows["/clock"][2]) == 1


def test_echo_prints_decoded_messages_and_stops_after_count(monitors):
    assert monitors["echo"].returncode == 0, monitors["echo"].stderr
    values = [float(v) for v in re.findall(r"^data: ([-0-9.e+]+)$", monitors["echo"].stdout, re.M)]
    assert len(values) == 3 and values == sorted(values) and values[1] - values[0] == 1.0


def test_dashboard_shows_live_theta_sim_time_and_rates(monitors):
    proc = monitors["dashboard"]
    assert proc.returncode == 0, proc.stderr
    frame = proc.stdout.split("deadzone_es_ros dashboard")[-1]
    theta = float(re.search(r"θ \[rad\]\s+([-+0-9.e]+)", frame).group(1))
    sim = float(re.search(r"sim time\s+([0-9.]+) s", frame).group(1))
    assert theta > 0 and sim == pytest.approx(theta * 0.01, abs=0.05)          # θ = k, t = k·10 ms
    rate = float(re.search(r"/theta\s+\d+\s+([0-9.]+)", frame).group(1))
    assert rate == pytest.approx(WALL_HZ, rel=0.15)
    assert re.search(r"/u\s+0\s+—", frame)                                      # nobody publishes /u


def test_rate_window_statistics_match_ros2_topic_hz_definitions():
    window = RateWindow(3)
    for t in (0.0, 0.1, 0.3, 0.4, 0.5):       # keeps the last 3 periods: 0.2, 0.1, 0.1
        window.add(t)
    stats = window.stats()
    assert stats["window"] == 3 and stats["rate"] == pytest.approx(1 / (0.4 / 3))
    assert stats["min"] == pytest.approx(0.1) and stats["max"] == pytest.approx(0.2)
    assert stats["std"] == pytest.approx(0.04714045, rel=1e-6)
    assert format_hz("/x", None) == "/x: no new messages"
