"""``deadzone-es monitor foxglove`` seen by a client nobody here wrote, and the Foxglove layout.

The client is the reference ``@foxglove/ws-protocol`` client with Foxglove's ROS 2 decoders
(``@foxglove/rosmsg``, ``@foxglove/rosmsg2-serialization``) under Node, pinned by the
package.json / package-lock.json in tests/foxglove_client/ and installed there with ``npm ci``
when missing (a fresh clone). Without node or npm on the host those tests are skipped, saying so.

One lockstep graph (5 s, ES from 1 s) runs with the server as a second observer, so the graph
waits for the server's subscriptions and every message reaches it; the client subscribes to
every channel before the graph starts. The client's decoded messages are compared with what
the graph's own observer received: the same count on every topic and the same values, bit for
bit. Every wait is on an event, with generous deadlines.
"""

import contextlib
import fcntl
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading

import numpy as np
import pytest

from deadzone_es_ros.core.topology import BY_NAME, TOPICS, topics_for
from deadzone_es_ros.io.foxglove import (FIG45_PANELS, LISTENING, SUBPROTOCOL, channel_specs, fig45_layout,
                                         layout_json, plot_panels)

from .paths import DEADLINE_S, ROOT, wait_for

DEADZONE_ES = os.path.join(os.path.dirname(sys.executable), "deadzone-es")
CLIENT_DIR = os.path.join(ROOT, "tests", "foxglove_client")
LAYOUT = os.path.join(ROOT, "config", "foxglove_layout.json")
OVERRIDES = {"simulation.t_end": 5.0, "extremum_seeker.start_time": 1.0}
TS_NS = 10_000_000                       # config/physical.yaml: Ts = 0.01 s
NPM_CI_TIMEOUT_S = 900                   # a fresh clone downloads the client's 12 packages


class Lines:
    """A process whose stdout is collected line by line (a reader thread)."""

    def __init__(self, cmd, env=None, cwd=ROOT):
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                                     env=env)
        self.lines = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(iter(self.proc.stdout.readline, "")),
                                       daemon=True)
        self.reader.start()

    def find(self, text):
        return next((line for line in list(self.lines) if text in line), None)

    def finish(self):
        err = self.proc.stderr.read()
        self.proc.wait(timeout=DEADLINE_S)
        self.reader.join(timeout=DEADLINE_S)
        return self.proc.returncode, err

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def _monitor(*args, env=None):
    return Lines([DEADZONE_ES, "monitor", "foxglove", *args], env=env)


def _url(monitor):
    line = wait_for(lambda: monitor.find(LISTENING) or (monitor.proc.poll() is not None and "exited"),
                    what="the server's 'serving' line")
    assert line != "exited", monitor.finish()
    return line.split(" on ", 1)[1].split()[0]


@pytest.fixture(scope="module")
def node_client():
    """``node client.js`` of tests/foxglove_client, its packages installed (npm ci) if missing."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        pytest.skip("node and npm are needed for the reference @foxglove/ws-protocol client "
                    f"(node: {node or 'absent'}, npm: {npm or 'absent'})")
    with open(os.path.join(CLIENT_DIR, ".install.lock"), "w") as lock:      # parallel workers install once
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not os.path.isdir(os.path.join(CLIENT_DIR, "node_modules", "@foxglove", "ws-protocol")):
            done = subprocess.run([npm, "ci", "--no-audit", "--no-fund"], cwd=CLIENT_DIR, capture_output=True,
                                  text=True, timeout=NPM_CI_TIMEOUT_S)
            assert done.returncode == 0, f"npm ci in {CLIENT_DIR} failed:\n{done.stdout}\n{done.stderr}"
    return [node, os.path.join(CLIENT_DIR, "client.js")]


def _records(client, event):
    return [r for r in (json.loads(line) for line in list(client.lines)) if r["event"] == event]


@pytest.fixture(scope="module")
def served_run(module_graph, node_client):
    """monitor foxglove --use-sim-time, the Node client subscribed to every channel, one lockstep
    run, then SIGINT to the server. Returns (the graph's result, the client's records, exit codes)."""
    pytest.importorskip("rclpy")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    monitor = _monitor("--port", "0", "--use-sim-time", env=env)
    client = None
    try:
        url = _url(monitor)
        topics = [spec.topic for spec in channel_specs("/")]
        client = Lines([*node_client, url, SUBPROTOCOL, *topics], cwd=CLIENT_DIR)
        wait_for(lambda: _records(client, "subscribed") or client.proc.poll() is not None,
                 what="the client subscribed to every channel")
        assert client.proc.poll() is None, client.finish()
        wait_for(lambda: all(monitor.find(f"subscribed to {topic}") for topic in topics),
                 what="the server reporting the client's subscription to every channel")
        g = module_graph(OVERRIDES, mode="lockstep", observers=2)       # this observer + the server
        reason = g.run(timeout=600, stall_s=60)
        result = g.stop()
        assert reason == "done", (reason, result.observed.counts)
        expected = result.observed.counts

        def client_has_all():
            got = {}
            for record in _records(client, "message"):
                got[record["topic"]] = got.get(record["topic"], 0) + 1
            return all(got.get(topic, 0) >= count for topic, count in expected.items())
        wait_for(client_has_all, timeout=120, what="the client's messages catching up with the graph's")
        monitor.proc.send_signal(signal.SIGINT)                           # Ctrl-C
        monitor_exit = monitor.finish()
        client_exit = client.finish()                                     # the server closed the connection
        return result, [json.loads(line) for line in client.lines], monitor_exit, client_exit, monitor.lines
    finally:
        for proc in (monitor, client):
            if proc is not None:
                proc.kill()


def _messages(records, topic):
    return [r for r in records if r["event"] == "message" and r["topic"] == topic]


@pytest.mark.graph
def test_server_exits_0_on_sigint_and_the_client_sees_the_connection_close(served_run):
    _result, _records, (code, err), (client_code, client_err), _lines = served_run
    assert code == 0 and "Traceback" not in err, err
    assert client_code == 0, client_err


@pytest.mark.graph
def test_every_graph_topic_is_advertised_with_its_ros2_schema_and_cdr_encoding(served_run):
    records = served_run[1]
    advertised = {r["topic"]: r for r in records if r["event"] == "advertise"}
    assert set(advertised) == {t.name for t in TOPICS}
    for topic in TOPICS:
        assert advertised[topic.name]["schemaName"] == topic.type, topic.name
        assert advertised[topic.name]["encoding"] == "cdr" and advertised[topic.name]["schemaEncoding"] == "ros2msg"


@pytest.mark.graph
def test_client_decodes_every_message_the_graph_published_with_the_same_values(served_run):
    result, records, *_ = served_run
    observed = result.observed
    for topic in topics_for("lockstep"):
        got = _messages(records, topic.name)
        assert len(got) == observed.counts.get(topic.name, 0), topic.name   # none lost, none extra
        if topic.series and got:
            values = np.array([m["message"]["data"] for m in got], dtype=float)
            assert np.array_equal(values, observed.series(topic.series)), topic.name   # bit for bit
    stamps = [m["message"]["header"]["stamp"] for m in _messages(records, "/measurement")]
    assert np.array_equal([s["sec"] * 1_000_000_000 + s["nanosec"] for s in stamps], observed.measurement_stamps_ns)
    clocks = [m["message"]["clock"] for m in _messages(records, "/clock")]
    assert [c["sec"] * 1_000_000_000 + c["nanosec"] for c in clocks] == [k * TS_NS for k in range(len(clocks))]


@pytest.mark.graph
def test_use_sim_time_serves_the_clock_and_stamps_messages_in_simulated_time(served_run):
    result, records, *_ = served_run
    steps = result.observed.counts["/theta"]
    times = [int(r["timestamp"]) for r in records if r["event"] == "time"]
    assert times == [k * TS_NS for k in range(steps)]                   # one time event per /clock tick
    for topic in ("/theta", "/delta_hat", "/cost", "/gradient"):
        stamps = np.array([int(m["timestamp"]) for m in _messages(records, topic)])
        # stamped with the last /clock the server had: never decreasing, within the run's t_k
        assert np.all(np.diff(stamps) >= 0) and stamps[0] >= 0 and stamps[-1] <= (steps - 1) * TS_NS, topic
        assert stamps[-1] >= stamps[0] + TS_NS, topic                   # they move with simulated time


@pytest.mark.graph
def test_server_exits_0_on_sigterm(node_client):
    monitor = _monitor("--port", "0")
    try:
        url = _url(monitor)
        client = Lines([*node_client, url, SUBPROTOCOL, "/theta"], cwd=CLIENT_DIR)
        try:
            wait_for(lambda: _records(client, "subscribed"), what="the client subscribed to /theta")
            monitor.proc.send_signal(signal.SIGTERM)
            code, err = monitor.finish()
            assert code == 0 and "Traceback" not in err, err
            client_code, client_err = client.finish()
            assert client_code == 0, client_err                             # closed by the server, not killed
        finally:
            client.kill()
    finally:
        monitor.kill()


@pytest.mark.parametrize("port", ["65536", "-1"])
def test_port_out_of_range_is_one_line_and_exit_2(port):
    done = subprocess.run([DEADZONE_ES, "monitor", "foxglove", "--port", port], capture_output=True, text=True,
                          timeout=DEADLINE_S * 2, cwd=ROOT)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and "--port must be an integer in [0, 65535]" in done.stderr


def test_port_in_use_is_one_line_and_exit_2():
    with contextlib.closing(socket.socket()) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([DEADZONE_ES, "monitor", "foxglove", "--port", str(port)], capture_output=True,
                              text=True, timeout=DEADLINE_S * 2, cwd=ROOT)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and f"cannot serve on 127.0.0.1:{port}" in done.stderr
    assert "in use" in done.stderr and "Traceback" not in done.stderr


def test_shipped_layout_is_the_one_generated_from_the_topology_table():
    with open(LAYOUT, encoding="utf-8") as handle:
        assert handle.read() == layout_json("/")


def test_layout_has_the_fig_4_5_panels_plotting_float64_data_against_message_time():
    with open(LAYOUT, encoding="utf-8") as handle:
        panels = plot_panels(json.load(handle))
    assert [title for title, _ in panels] == [title for _, title in FIG45_PANELS]
    for (title, series), (topic, _) in zip(panels, FIG45_PANELS):
        assert [s["value"] for s in series] == [f"{topic}.data"], title
        assert BY_NAME[topic].type == "std_msgs/msg/Float64" and series[0]["timestampMethod"] == "receiveTime"


def test_layout_for_a_namespace_plots_the_namespaced_topics():
    panels = plot_panels(fig45_layout("robot1"))
    assert [series[0]["value"] for _, series in panels] == [f"/robot1{topic}.data" for topic, _ in FIG45_PANELS]


def test_preview_draws_each_layout_panel_from_the_bag_series_it_names(tmp_path):
    from deadzone_es_ros.io.bag import BagReader, read_float_series
    from deadzone_es_ros.io.foxglove_preview import main, series_from_bag

    bag = os.path.join(ROOT, "tests", "fixtures", "bag_v0_1_0")
    with open(LAYOUT, encoding="utf-8") as handle:
        values = [series[0]["value"] for _, series in plot_panels(json.load(handle))]
    drawn = series_from_bag(BagReader(bag), values)
    recorded = read_float_series(BagReader(bag), [topic for topic, _ in FIG45_PANELS])
    for value, (topic, _) in zip(values, FIG45_PANELS):
        times, ys = drawn[value]
        assert len(ys) > 0 and np.array_equal(ys, recorded[topic]), value
        assert np.all(np.diff(times) >= 0), value                       # against the messages' log time
    stamps = series_from_bag(BagReader(bag), ["/measurement.header.stamp.nanosec"])["/measurement.header.stamp.nanosec"][1]
    assert np.array_equal(stamps, [m.decode().header.stamp.nanosec for m in BagReader(bag).messages(["/measurement"])])
    out = tmp_path / "layout.png"
    assert main([bag, str(out), "--layout", LAYOUT]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_preview_of_a_missing_bag_is_one_line_and_exit_2(tmp_path, capsys):
    from deadzone_es_ros.io.foxglove_preview import main

    assert main([str(tmp_path / "nothing"), str(tmp_path / "x.png"), "--layout", LAYOUT]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("foxglove_preview: error:")


def test_channels_are_the_table_topics_in_the_namespace_with_clock_global():
    specs = channel_specs("robot1")
    assert [s.table_name for s in specs] == [t.name for t in TOPICS]
    assert {s.topic for s in specs} == {"/clock"} | {f"/robot1{t.name}" for t in TOPICS if t.name != "/clock"}
    assert all(s.type == BY_NAME[s.table_name].type and s.schema for s in specs)
    float64 = next(s for s in specs if s.table_name == "/theta")
    assert float64.schema.strip() == "float64 data"


def test_every_layout_series_is_a_channel_of_the_live_server():
    channels = {s.topic for s in channel_specs("/")}
    for _, series in plot_panels(fig45_layout("/")):
        assert series[0]["value"].rsplit(".", 1)[0] in channels
