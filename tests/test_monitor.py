"""``deadzone-es monitor``: list, hz (wall and simulated time), echo and dashboard on a live publisher.

One fixture runs every monitor command at once against one fake plant that publishes a finite
burst once all monitors are subscribed; each monitor is stopped (Ctrl-C) once its output shows
it has taken the whole burst. Assertions are about behaviour (decoded values, simulated time,
report format), never about how fast this host publishes or delivers.
"""

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from deadzone_es_ros.cli.verbs.monitor import RateWindow, format_hz, render_dashboard  # noqa: E402

from .paths import DEADLINE_S, ROOT, ros_domain, wait_for  # noqa: E402

DOMAIN = ros_domain(24)
DEADZONE_ES = os.path.join(os.path.dirname(sys.executable), "deadzone-es")
BURST = 300              # messages of the fake plant
WALL_HZ = 200.0          # its publishing pace (not asserted)
SIM_STEP_S = 0.1         # simulated time per message: 10 Hz in /clock time, far from any wall rate


class FakePlant:
    """/clock(t_k) then /theta(θ = k), t_k = k·SIM_STEP_S, with the graph's QoS; ``burst()``
    publishes BURST steps and stops (the publishers stay up)."""

    def __init__(self):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from deadzone_es_ros.ros.message_types import message_class
        from deadzone_es_ros.ros.qos import topic_qos

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("fake_plant", context=self.context)
        self.Clock, self.Float64 = message_class("rosgraph_msgs/msg/Clock"), message_class("std_msgs/msg/Float64")
        self.theta = self.node.create_publisher(self.Float64, "/theta", topic_qos("/theta"))
        self.clock = self.node.create_publisher(self.Clock, "/clock", topic_qos("/clock"))

    def burst(self):
        start = time.monotonic()
        for k in range(BURST):
            tick = self.Clock()
            tick.clock.sec, tick.clock.nanosec = divmod(round(k * SIM_STEP_S * 1e9), 1_000_000_000)
            self.clock.publish(tick)
            self.theta.publish(self.Float64(data=float(k)))
            delay = start + (k + 1) / WALL_HZ - time.monotonic()     # pacing only, nothing waits on it
            if delay > 0:
                time.sleep(delay)

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


class Monitor:
    """A ``deadzone-es monitor`` process whose stdout is collected line by line."""

    def __init__(self, args, env):
        self.proc = subprocess.Popen([DEADZONE_ES, "monitor", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
        self.lines = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(iter(self.proc.stdout.readline, "")),
                                       daemon=True)
        self.reader.start()

    def text(self, since=0):
        return "".join(self.lines[since:])

    def interrupt(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)          # Ctrl-C

    def finish(self):
        err = self.proc.stderr.read()
        self.proc.wait(timeout=DEADLINE_S)
        self.reader.join(timeout=DEADLINE_S)
        return subprocess.CompletedProcess(self.proc.args, self.proc.returncode, self.text(), err)


def _frames(text):
    return text.split("deadzone_es_ros dashboard")[1:]


def _theta_count(frame):
    match = re.search(r"^\s*/theta\s+(\d+)", frame, re.M)
    return int(match.group(1)) if match else 0


@pytest.fixture(scope="module")
def monitors():
    """Every monitor command at once against one burst; returns {name: CompletedProcess}."""
    pytest.importorskip("rclpy")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    commands = {
        "list": ["list", "--wait", "8"],
        "hz": ["hz", "/theta"],
        "hz_sim": ["hz", "/theta", "--use-sim-time"],
        "echo": ["echo", "/theta", "--count", "3", "--duration", "600"],
        "dashboard": ["dashboard", "--refresh", "0.5"],
    }
    plant = FakePlant()
    running = {}
    try:
        running = {name: Monitor(args, env) for name, args in commands.items()}
        wait_for(lambda: plant.theta.get_subscription_count() >= 4 and plant.clock.get_subscription_count() >= 2,
                 timeout=60, what="hz, hz --use-sim-time, echo and dashboard subscribed")
        marks = {name: len(m.lines) for name, m in running.items()}
        plant.burst()
        for name in ("hz", "hz_sim"):         # a report with the burst, then one with nothing new
            wait_for(lambda: re.search(r"average rate.*no new messages", running[name].text(marks[name]), re.S),
                     what=f"monitor {name} reporting the burst and then no new messages")

        def dashboard_settled():
            frames = _frames(running["dashboard"].text(marks["dashboard"]))
            return len(frames) >= 2 and _theta_count(frames[-1]) > 0 and frames[-1].split("wall")[1].split(
                "s", 1)[1] == frames[-2].split("wall")[1].split("s", 1)[1]
        wait_for(dashboard_settled, what="two identical dashboard frames after the burst")
        for name in ("hz", "hz_sim", "dashboard"):
            running[name].interrupt()
        results = {name: m.finish() for name, m in running.items()}
    finally:
        for m in running.values():
            if m.proc.poll() is None:
                m.proc.kill()
                m.proc.wait()
        plant.close()
    return results


def _reports(text):
    """(rate, min, max, std, window) of every report with data."""
    return [tuple(float(x) for x in match) for match in re.findall(
        r"average rate: ([0-9.]+)\n\tmin: ([0-9.]+)s max: ([0-9.]+)s std dev: ([0-9.]+)s window: (\d+)", text)]


@pytest.mark.graph
def test_hz_reports_consistent_period_statistics_and_exits_0_on_ctrl_c(monitors):
    proc = monitors["hz"]
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    reports = _reports(proc.stdout)
    assert reports, proc.stdout
    rate, shortest, longest, std, window = reports[-1]
    assert rate > 0 and shortest <= 1 / rate <= longest and std >= 0
    assert 1 <= window <= BURST - 1
    assert proc.stdout.rstrip().endswith("/theta: no new messages")


@pytest.mark.graph
def test_hz_with_use_sim_time_measures_periods_in_clock_time(monitors):
    proc = monitors["hz_sim"]
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    rate, shortest, longest, _, window = _reports(proc.stdout)[-1]
    # /clock advances SIM_STEP_S per message: 1/SIM_STEP_S Hz; a lost sample only lowers it
    assert 0.3 / SIM_STEP_S <= rate <= 1.05 / SIM_STEP_S, proc.stdout[-500:]
    assert longest >= SIM_STEP_S * 0.99 and window >= 2


@pytest.mark.graph
def test_list_shows_topics_types_and_endpoint_counts(monitors):
    assert monitors["list"].returncode == 0, monitors["list"].stderr
    rows = {line.split()[0]: line.split() for line in monitors["list"].stdout.splitlines()[1:]}
    assert rows["/theta"][1] == "std_msgs/msg/Float64" and int(rows["/theta"][2]) == 1
    assert rows["/clock"][1] == "rosgraph_msgs/msg/Clock" and int(rows["/clock"][2]) == 1


@pytest.mark.graph
def test_echo_prints_decoded_messages_and_stops_after_count(monitors):
    assert monitors["echo"].returncode == 0, monitors["echo"].stderr
    values = [float(v) for v in re.findall(r"^data: ([-0-9.e+]+)$", monitors["echo"].stdout, re.M)]
    assert len(values) == 3 and values == sorted(values) and values[1] - values[0] == 1.0


@pytest.mark.graph
def test_dashboard_shows_live_theta_sim_time_and_rates(monitors):
    proc = monitors["dashboard"]
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    frame = _frames(proc.stdout)[-1]
    theta = float(re.search(r"θ \[rad\]\s+([-+0-9.e]+)", frame).group(1))
    sim = float(re.search(r"sim time\s+([0-9.]+) s", frame).group(1))
    assert theta > 0 and sim == pytest.approx(theta * SIM_STEP_S, abs=2.5 * SIM_STEP_S)   # θ = k, t = k·Δ
    count, rate = re.search(r"/theta\s+(\d+)\s+([0-9.]+)", frame).groups()
    assert 0 < int(count) <= BURST and float(rate) > 0
    assert re.search(r"/u\s+0\s+—", frame)                                      # nobody publishes /u


def test_dashboard_rows_are_the_labelled_topics_of_the_table():
    from deadzone_es_ros.core.topology import TOPICS

    window = RateWindow(10)
    text = render_dashboard({"/theta": 0.5}, {"/theta": window}, 1.25, 3.0)
    for topic in TOPICS:
        if topic.label:
            assert re.search(rf"^  {re.escape(topic.label)}\s", text, re.M), topic.label
    assert re.search(r"θ \[rad\]\s+\+0\.5$", text, re.M) and "sim time     1.250 s" in text


def test_rate_window_statistics_match_ros2_topic_hz_definitions():
    window = RateWindow(3)
    for t in (0.0, 0.1, 0.3, 0.4, 0.5):       # keeps the last 3 periods: 0.2, 0.1, 0.1
        window.add(t)
    stats = window.stats()
    assert stats["window"] == 3 and stats["rate"] == pytest.approx(1 / (0.4 / 3))
    assert stats["min"] == pytest.approx(0.1) and stats["max"] == pytest.approx(0.2)
    assert stats["std"] == pytest.approx(0.04714045, rel=1e-6)
    assert format_hz("/x", None) == "/x: no new messages"
