"""``deadzone-es replay``: same messages, same order, original timing (scaled by --rate).

Timing is checked in bag (simulated) time: the playback plan's due times are the recorded
log-time offsets divided by the rate, and ``--clock`` publishes exactly the recorded instants.
How closely the host keeps a wall-clock schedule is not asserted (that is a benchmark).
"""

import os
import struct
import subprocess
import sys

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from deadzone_es_ros.cli.verbs.replay import Send, playback_plan, qos_spec_from_profiles  # noqa: E402
from deadzone_es_ros.core.topology import DATA_QOS, BY_NAME, PLANT_OUTPUT_TOPICS  # noqa: E402
from deadzone_es_ros.io.bag import BagWriter  # noqa: E402

from .background_node import BackgroundNode  # noqa: E402
from .paths import DEADLINE_S, ROOT, ros_domain, wait_for  # noqa: E402

DOMAIN = ros_domain(23)
DEADZONE_ES = os.path.join(os.path.dirname(sys.executable), "deadzone-es")
TS_NS = 10_000_000
STEPS = 150
BAG_TOPICS = ("/clock", "/theta", "/u", "/delta")
CLOCK_TIMES = [k * TS_NS for k in range(STEPS)]


def float64_cdr(value):
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


def clock_cdr(ns):
    return b"\x00\x01\x00\x00" + struct.pack("<iI", ns // 10**9, ns % 10**9)


def make_bag(path, cut_fraction=None):
    """A lockstep-like bag: per step /clock, /theta, /u, /delta at t_k = k·10 ms."""
    writer = BagWriter(path, chunk_size=2048)
    for topic in BAG_TOPICS:
        writer.add_topic(topic, BY_NAME[topic].type)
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


# ----------------------------------------------------------------------------------------------
# ROS-free: the playback plan and the QoS choice
# ----------------------------------------------------------------------------------------------

MESSAGES = [(1_000_000_000 + k * TS_NS, topic, float64_cdr(k)) for k in range(5) for topic in ("/theta", "/u")]


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_playback_plan_keeps_recorded_order_and_spacing_in_bag_time_scaled_by_rate(rate):
    plan = playback_plan(MESSAGES, rate)
    assert [(s.stamp_ns, s.topic, s.data) for s in plan] == MESSAGES          # same messages, same order
    assert [s.due_s for s in plan] == [(t - MESSAGES[0][0]) / 1e9 / rate for t, _, _ in MESSAGES]
    assert all(s.data is not None for s in plan)


def test_playback_plan_with_clock_ticks_the_bag_time_just_before_each_new_instant():
    plan = playback_plan(MESSAGES, 2.0, clock=True)
    ticks = [s for s in plan if s.data is None]
    assert [s.stamp_ns for s in ticks] == sorted({t for t, _, _ in MESSAGES})  # each instant once, in order
    assert all(s.topic == "/clock" for s in ticks)
    for i, send in enumerate(plan):          # every message follows the tick of its own instant
        if send.data is not None:
            last_tick = next(s for s in reversed(plan[:i]) if s.data is None)
            assert last_tick.stamp_ns == send.stamp_ns and last_tick.due_s == send.due_s
    assert playback_plan([], 1.0, clock=True) == []
    assert plan[0] == Send(0.0, "/clock", MESSAGES[0][0], None)


def test_replay_qos_is_the_recorded_offer_else_the_graph_qos():
    assert qos_spec_from_profiles([], "/clock") == BY_NAME["/clock"].qos
    assert qos_spec_from_profiles([], "/theta") == BY_NAME["/theta"].qos
    offered = qos_spec_from_profiles([{"reliability": "best_effort", "durability": "transient_local",
                                       "depth": 500}], "/theta")
    assert (offered.reliability, offered.durability) == ("best_effort", "transient_local")
    assert offered.depth == max(500, BY_NAME["/theta"].qos.depth)          # never shallower than the graph's
    unnamed = qos_spec_from_profiles([{"reliability": "system_default", "durability": "unknown"}], "/x")
    assert (unnamed.reliability, unnamed.durability, unnamed.depth) == ("reliable", "volatile", DATA_QOS.depth)


def test_replay_rejects_a_topic_the_bag_does_not_have(tmp_path):
    bag = make_bag(tmp_path / "bag")
    proc = replay(bag, "--topics", "/gradient")
    assert proc.returncode == 2 and "/gradient" in proc.stderr and "not in the bag" in proc.stderr


# ----------------------------------------------------------------------------------------------
# Through DDS: a replay process and an in-process listener
# ----------------------------------------------------------------------------------------------

class Listener(BackgroundNode):
    """In-process subscriber (graph QoS: reliable, /clock too) keeping the values in arrival order."""

    def __init__(self, topics=BAG_TOPICS):
        from deadzone_es_ros.ros.message_types import message_class
        from deadzone_es_ros.ros.qos import topic_qos

        super().__init__("replay_listener", DOMAIN)
        self.got = {topic: [] for topic in topics}
        for topic in topics:
            def callback(msg, topic=topic):
                value = msg.data if topic != "/clock" else msg.clock.sec * 10**9 + msg.clock.nanosec
                self.got[topic].append(value)
            self.node.create_subscription(message_class(BY_NAME[topic].type), topic, callback,
                                          topic_qos(topic, depth=1000))
        self.start()

    def values(self, topic):
        return list(self.got[topic])

    def wait_for_count(self, topic, count):
        wait_for(lambda: len(self.got[topic]) >= count, what=f"{count} messages on {topic}")

    def close(self):
        super().close(timeout_s=1.0)


@pytest.fixture
def listener():
    pytest.importorskip("rclpy")
    node = Listener()
    yield node
    node.close()


def replay(bag, *args, timeout=120):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    return subprocess.run([DEADZONE_ES, "replay", str(bag), *args], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=timeout)


WAIT = ("--wait-for-subscribers", "1", "--wait-timeout", str(DEADLINE_S))


@pytest.mark.graph
@pytest.mark.parametrize("rate", [1.0, 4.0])
def test_replay_republishes_the_same_messages_in_order_and_clock_gives_the_recorded_instants(
        tmp_path, listener, rate):
    bag = make_bag(tmp_path / "bag")
    proc = replay(bag, "--rate", str(rate), "--topics", "/theta", "/u", "--clock", *WAIT)
    assert proc.returncode == 0, proc.stderr
    assert f"replayed {2 * STEPS} messages of 1.49 s of bag time at rate {rate:g}" in proc.stderr, proc.stderr
    for topic in ("/theta", "/u", "/clock"):
        listener.wait_for_count(topic, STEPS)
    assert listener.values("/theta") == [0.5 * k for k in range(STEPS)]
    assert listener.values("/u") == [-float(k) for k in range(STEPS)]
    assert listener.values("/delta") == []
    # simulated time: one tick per recorded instant, the bag's times, at any rate
    assert listener.values("/clock") == CLOCK_TIMES


@pytest.mark.graph
def test_plant_outputs_only_with_clock_drives_consumers_with_recorded_plant_data(tmp_path, listener):
    bag = make_bag(tmp_path / "bag")
    proc = replay(bag, "--plant-outputs-only", "--clock", "--rate", "3", *WAIT)
    assert proc.returncode == 0, proc.stderr
    assert set(PLANT_OUTPUT_TOPICS) >= {"/theta", "/clock"}
    listener.wait_for_count("/theta", STEPS)
    listener.wait_for_count("/clock", STEPS)
    assert listener.values("/theta") == [0.5 * k for k in range(STEPS)]
    assert listener.values("/u") == [] and listener.values("/delta") == []      # the controller's, not played
    assert listener.values("/clock") == CLOCK_TIMES          # the recorded /clock is replaced, not doubled


@pytest.mark.graph
def test_truncated_bag_plays_its_readable_prefix_and_says_so(tmp_path, listener):
    bag = make_bag(tmp_path / "cut", cut_fraction=0.5)
    proc = replay(bag, "--topics", "/theta", "--rate", "4", *WAIT)
    assert proc.returncode == 1
    assert "truncated after" in proc.stderr and "playing the readable part" in proc.stderr
    assert "Traceback" not in proc.stderr
    played = int(proc.stderr.split("replayed ")[1].split()[0])
    assert 0 < played < STEPS
    listener.wait_for_count("/theta", played)
    assert listener.values("/theta") == [0.5 * k for k in range(played)]
