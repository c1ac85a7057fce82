"""Bags recorded by earlier versions stay readable: ``tests/fixtures/bag_v0_1_0`` (version 0.1.0).

Its run metadata uses the old flat parameter names (``model``) and lacks parameters added
since; ``bag_v0_1_0.summary.json`` is what 0.1.0's ``deadzone-es summarize`` printed. The
current ``summarize`` must print exactly that, ``plot`` must draw it, the reader must read
every topic, and ``replay`` must play it (see tests/fixtures/README.md).
"""

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from deadzone_es_ros.core.parameters import defaults
from deadzone_es_ros.core.topology import BY_NAME, TOPICS
from deadzone_es_ros.io.bag import BagReader, message_definition, read_float_series, type_description_hash
from deadzone_es_ros.io.recorded_run import load_recorded_run

from .paths import ROOT, ros_domain

FIXTURES = os.path.join(ROOT, "tests", "fixtures")
BAG = os.path.join(FIXTURES, "bag_v0_1_0")
SUMMARY = os.path.join(FIXTURES, "bag_v0_1_0.summary.json")
CLI = [sys.executable, "-m", "deadzone_es_ros.cli"]
#: Messages per topic in the fixture (3 s lockstep run at Ts = 10 ms; u(N) and δ(N) one more,
#: /clock from before the first step on).
COUNTS = {"/clock": 312, "/measurement": 300, "/theta": 300, "/u": 301, "/delta": 301, "/delta_hat": 300,
          "/cost": 300, "/gradient": 300}
REPLAY_DOMAIN = ros_domain(29)


def deadzone_es(*args, timeout=180, **kwargs):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout, **kwargs)


@pytest.fixture
def fixture_bag(tmp_path):
    """A copy of the fixture bag (so no verb can write next to the checked-in one)."""
    copy = tmp_path / "bag_v0_1_0"
    shutil.copytree(BAG, copy)
    return copy


def msg_fields(text):
    lines = (line.split("#", 1)[0].strip() for line in text.splitlines())
    return [line for line in lines if line]


def test_summarize_reproduces_the_summary_version_0_1_0_printed(fixture_bag, tmp_path):
    with open(SUMMARY, encoding="utf-8") as handle:
        stored_text = handle.read()
    stored = json.loads(stored_text)
    out = tmp_path / "summary.json"
    proc = deadzone_es("summarize", str(fixture_bag), "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == stored_text                 # every key and digit, as printed then
    got = json.loads(out.read_text(encoding="utf-8"))
    assert set(got) == set(stored)
    for key, value in stored.items():
        assert type(got[key]) is type(value) and got[key] == value, key


def test_plot_of_the_old_bag_writes_a_png(fixture_bag, tmp_path):
    png = tmp_path / "old.png"
    proc = deadzone_es("plot", str(fixture_bag), "--out", str(png))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout.strip() == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_reader_reads_every_topic_of_the_old_bag():
    reader = BagReader(BAG)
    topics = reader.topics()
    assert reader.truncation is None
    assert {name: info.count for name, info in topics.items()} == COUNTS
    info = yaml.safe_load(open(os.path.join(BAG, "metadata.yaml"), encoding="utf-8"))["rosbag2_bagfile_information"]
    assert {e["topic_metadata"]["name"]: e["message_count"] for e in info["topics_with_message_count"]} == COUNTS
    assert info["message_count"] == sum(COUNTS.values())
    for name, entry in topics.items():
        assert entry.type == BY_NAME[name].type
        # written by 0.1.0 from the installed interface files; today from rosbags' typestore:
        # the same RIHS01 hash, the same fields (0.1.0's schema text also kept the comments)
        assert entry.type_hash == type_description_hash(entry.type)
        assert msg_fields(entry.definition) == msg_fields(message_definition(entry.type))
        assert entry.qos_profiles[0]["reliability"] == "reliable"
    theta = read_float_series(BagReader(BAG), ["/theta"])["/theta"]
    assert len(theta) == 300 and np.all(np.isfinite(theta))
    states = [m.decode() for m in BagReader(BAG).messages(["/measurement"])]
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
    assert stamps == [k * 10_000_000 for k in range(300)]          # t_k = k Ts
    assert all(len(s.name) == len(s.position) for s in states)


def test_old_run_metadata_builds_the_current_configuration():
    run = load_recorded_run(BAG)
    old = run.run_metadata["parameters"]
    assert "model" in old and "plant.model" not in old              # the 0.1.0 name
    assert run.config.plant.model == run.model == "physical"        # renamed
    assert "model" not in run.config.parameters
    missing = set(defaults()) - set(old)
    assert missing                                                  # parameters added since 0.1.0 ...
    for name in missing - {"plant.model"}:
        assert run.config.parameters[name] == defaults()[name], name   # ... take their defaults
    assert run.sample_time == 0.01 and run.steps == 300 and run.mode == "lockstep"
    assert run.es_start_step == 100 and run.cost_window == 180 and run.true_dead_zone == 2.0
    assert run.truncation is None and run.wall_time_s == pytest.approx(0.412112243, abs=1e-12)
    assert {name: len(values) for name, values in run.signals.items()} == {t.series: 300 for t in TOPICS
                                                                           if t.series}


@pytest.mark.graph
def test_replay_plays_the_old_bag(tmp_path):
    rclpy = pytest.importorskip("rclpy")
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    expected = read_float_series(BagReader(BAG), ["/theta"])["/theta"]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(REPLAY_DOMAIN))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=REPLAY_DOMAIN, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("old_bag_listener", context=context)
    got = []
    node.create_subscription(Float64, "/theta", lambda m: got.append(m.data),
                             QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                                        history=HistoryPolicy.KEEP_LAST))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    player = subprocess.Popen([*CLI, "replay", BAG, "--topics", "/theta", "--rate", "1",
                               "--wait-for-subscribers", "1", "--wait-timeout", "60"],
                              env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while player.poll() is None or len(got) < len(expected):
            if player.poll() is not None and player.returncode != 0:
                break
            assert time.monotonic() < deadline, f"replay did not deliver the bag: {len(got)} of {len(expected)}"
            executor.spin_once(timeout_sec=0.05)
    finally:
        if player.poll() is None:
            player.kill()
        _, err = player.communicate(timeout=30)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert player.returncode == 0, err
    assert "replayed 300 messages" in err
    assert got == expected
