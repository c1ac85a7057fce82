"""``deadzone-es replay``: same messages, same order, original spacing (scaled by --rate)."""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
rclpy = pytest.importorskip("rclpy")

from deadzone_es_ros.io.bag import GRAPH_TOPICS, BagWriter  # noqa: E402

from .paths import ROOT, ros_domain  # noqa: E402

DOMAIN = ros_domain(23)
DEADZONE_ES = os.path.join(os.path.dirname(sys.executable), "deadzone-es")
TS_NS = 10_000_000
STEPS = 150


def float64_cdr(value):
    import struct
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


def clock_cdr(ns):
    import struct
    return b"\x00\x01\x00\x00" + struct.pack("<iI", ns // 10**9, ns % 10**9)


def make_bag(path, cut_fraction=None):
    """A lockstep-like bag: per step /clock, /theta, /u, /delta at t_k = k·10 ms."""
    writer = BagWriter(path, chunk_size=2048)
    for topic in ("/clock", "/theta", "/u", "/delta"):
        writer.add_topic(topic, GRAPH_TOPICS[topic])
    for k in range(STEPS):
        t = k * TS_NS
        writer.write("/clock", clock_cdr(t), t)
        writer.write("/theta", float64_cdr(0.5 * k), t)
        writer.write("/u", float64_cdr(-float(k)), t)
        writer.write("/delta", float64_cdr(k + 0.25), t)
    writer.close()
    if cut_fraction is not None:
        mcap_file = path / f"{path.name}_0.mcap"
        data = mcap_file.read_bytes()
        mcap_file.write_bytes(data[:int(len(data) * cut_fraction)])
    return path


class Listener:
    """In-process subscriber of /theta, /u, /delta, /clock keeping (monotonic arrival, value)."""

    def __init__(self, topics=("/theta", "/u", "/delta", "/clock")):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("replay_listener", context=self.context)
        self.got = {topic: [] for topic in topics}
        for topic in topics:
            reliable = topic != "/clock"
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)

            def callback(msg, topic=topic):
                value = msg.data if topic != "/clock" else msg.clock.sec * 10**9 + msg.clock.nanosec
                self.got[topic].append((time.monotonic(), value))
            self.node.create_subscription(Clock if topic == "/clock" else Float64, topic, callback, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shut down by close()
            pass

    def values(self, topic):
        return [v for _, v in self.got[topic]]

    def times(self, topic):
        return np.array([t for t, _ in self.got[topic]])

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def listener():
    node = Listener()
    yield node
    node.close()


def replay(bag, *args, timeout=60):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    return subprocess.run([DEADZONE_ES, "replay", str(bag), *args], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=timeout)


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_republishes_the_same_messages_in_order_with_the_original_spacing(tmp_path, listener, rate):
    bag = make_bag(tmp_path / "bag")
    proc = replay(bag, "--rate", str(rate), "--topics", "/theta", "/u", "--wait-for-subscribers", "1")
    assert proc.returncode == 0, proc.stderr
    assert listener.values("/theta") == [0.5 * k for k in range(STEPS)]
    assert listener.values("/u") == [-float(k) for k in range(STEPS)]
    assert listener.values("/delta") == [] and listener.values("/clock") == []
    # θ(k) and u(k) were recorded at the same instant: they arrive together, step after step
    # (DDS orders each topic, not arrivals across topics)
    arrivals = listener.times("/theta")
    skew = np.abs(arrivals - listener.times("/u"))
    assert np.median(skew) < 0.001 and np.percentile(skew, 95) < 0.5 * TS_NS / 1e9 / rate
    # span after the first few samples: the very first ones can wait for the reverse discovery
    # handshake and then arrive in a burst, which is not replay timing
    expected_span = (STEPS - 1 - 5) * TS_NS / 1e9 / rate
    assert arrivals[-1] - arrivals[5] == pytest.approx(expected_span, abs=0.05)
    periods = np.diff(arrivals)
    assert np.median(periods) == pytest.approx(TS_NS / 1e9 / rate, abs=0.002)
    assert np.percentile(periods, 90) < 2 * TS_NS / 1e9 / rate    # a loaded host may stall a few steps


def test_plant_outputs_only_with_clock_drives_consumers_with_recorded_plant_data(tmp_path, listener):
    bag = make_bag(tmp_path / "bag")
    proc = replay(bag, "--plant-outputs-only", "--clock", "--rate", "3", "--wait-for-subscribers", "1")
    assert proc.returncode == 0, proc.stderr
    assert listener.values("/theta") == [0.5 * k for k in range(STEPS)]
    assert listener.values("/u") == [] and listener.values("/delta") == []      # the controller's, not played
    ticks = listener.values("/clock")             # best effort: allow a dropped tick, never a wrong one
    assert len(ticks) >= STEPS - 3 and set(ticks) <= {k * TS_NS for k in range(STEPS)} and ticks == sorted(ticks)


def test_truncated_bag_plays_its_readable_prefix_and_says_so(tmp_path, listener):
    bag = make_bag(tmp_path / "cut", cut_fraction=0.5)
    proc = replay(bag, "--topics", "/theta", "--rate", "4", "--wait-for-subscribers", "1")
    assert proc.returncode == 1
    assert "truncated after" in proc.stderr and "playing the readable part" in proc.stderr
    assert "Traceback" not in proc.stderr
    values = listener.values("/theta")
    assert 0 < len(values) < STEPS and values == [0.5 * k for k in range(len(values))]


def test_replay_rejects_a_topic_the_bag_does_not_have(tmp_path):
    bag = make_bag(tmp_path / "bag")
    proc = replay(bag, "--topics", "/gradient")
    assert proc.returncode == 2 and "/gradient" in proc.stderr and "not in the bag" in proc.stderr
