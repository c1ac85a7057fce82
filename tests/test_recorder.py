"""The ``recorder`` node: a recorded lockstep run of the real graph, clean stops, SIGKILL recovery.

No test here asserts wall-clock durations or rates: each waits for an event (a message count in
the flushed bag, a process exit) with a generous deadline.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import yaml

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
rclpy = pytest.importorskip("rclpy")

from deadzone_es_ros.core.topology import TOPICS, topics_for  # noqa: E402
from deadzone_es_ros.io.bag import BagError, BagReader, read_float_series  # noqa: E402
from deadzone_es_ros.io.parameter_files import load_config  # noqa: E402

from .paths import PHYSICAL, ROOT, ros_domain  # noqa: E402

pytestmark = pytest.mark.graph          # every test here starts ROS nodes

BIN = os.path.dirname(sys.executable)
GRAPH_DOMAIN, SIGNAL_DOMAIN, KILL_DOMAIN, LIVE_DOMAIN = (ros_domain(k) for k in (22, 25, 26, 28))
T_END = 5.0
#: topic -> type of every topic of a lockstep graph: what the recorder records of it by default
#: (/u_stamped is real time only: nobody publishes it in lockstep, so no bag topic is created).
GRAPH_TOPICS = {topic.name: topic.type for topic in topics_for("lockstep")}
#: Generous deadline for anything a loaded machine may be slow at (seconds).
DEADLINE_S = 120.0


def ros_env(domain):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED="1")
    return env


@pytest.fixture(scope="module", params=["recorder process", "composed recorder"])
def recorded_run(tmp_path_factory, request):
    """One lockstep run of plant, controller and extremum_seeker, recorded by the recorder: its own
    process, or composed with the nodes in graph_container with intra-process comms (it writes
    each message as it is published, no DDS delivery): the same bag either way."""
    from deadzone_es_ros.ros.orchestration.graph import Graph

    bag = tmp_path_factory.mktemp("rec") / "lockstep_bag"
    overrides = {"simulation.t_end": T_END, "extremum_seeker.start_time": 1.0}
    composed = {"compose": True, "intra_process": True} if request.param == "composed recorder" else {}
    with Graph([PHYSICAL], overrides, mode="lockstep", domain_id=GRAPH_DOMAIN, record_bag=str(bag),
               log_dir=str(tmp_path_factory.mktemp("logs")), match_timeout=DEADLINE_S, **composed) as graph:
        why = graph.run(timeout=DEADLINE_S * 3)
        result = graph.stop()
    assert why == "done", result.logs
    return bag, result, overrides


def test_recorder_stops_cleanly_and_reports_per_topic_counts(recorded_run):
    _, result, _ = recorded_run
    assert result.exit_codes["recorder"] == 0 and "recorder" not in result.killed
    log = result.logs["recorder"]
    assert "Traceback" not in log
    bag_counts = {name: info.count for name, info in BagReader(recorded_run[0]).topics().items()}
    for topic in GRAPH_TOPICS:
        assert f"{topic}: {bag_counts[topic]} messages" in log


def test_lockstep_bag_holds_every_published_message(recorded_run):
    bag, result, _ = recorded_run
    reader = BagReader(bag)
    messages = list(reader.messages())
    assert reader.truncation is None
    steps = int(round(T_END / 0.01))
    for topic in GRAPH_TOPICS:                              # all RELIABLE (/clock too): nothing may be lost
        seqs = [m.sequence for m in messages if m.topic == topic]
        assert len(seqs) == result.observed.counts[topic], topic       # what the observer received
        assert seqs == list(range(1, len(seqs) + 1)), topic            # = every DDS sequence number published
        assert f"{topic}: {len(seqs)} messages, " in result.logs["recorder"], topic
    assert "0 lost (sequence gaps)" in result.logs["recorder"].split("/clock:")[1].splitlines()[0]
    assert len([m for m in messages if m.topic == "/clock"]) >= steps    # t_0 … t_{N-1} (t_0 maybe repeated)
    assert len([m for m in messages if m.topic == "/theta"]) == steps
    # lockstep: times are simulated time, on the 10 ms grid, non-decreasing in file order
    log_times = np.array([m.log_time for m in messages])
    assert np.all(np.diff(log_times) >= 0) and np.all(log_times % 10_000_000 == 0)
    assert all(m.publish_time == m.log_time for m in messages)
    assert log_times[-1] <= steps * 10_000_000


def test_lockstep_bag_is_readable_with_mcap_ros2_and_rosbags(recorded_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag, result, _ = recorded_run
    mcap_file = bag / f"{bag.name}_0.mcap"
    with open(mcap_file, "rb") as handle:
        decoded = [(c.topic, msg) for _, c, _, msg in
                   make_reader(handle, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    theta = [msg.data for topic, msg in decoded if topic == "/theta"]
    np.testing.assert_array_equal(theta, result.observed.series("theta"))
    stamps = [msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec for t, msg in decoded if t == "/measurement"]
    np.testing.assert_array_equal(stamps, result.observed.measurement_stamps_ns)
    store = get_typestore(Stores.ROS2_JAZZY)
    for source in (bag, mcap_file):
        with AnyReader([source], default_typestore=store) as reader:
            counts = {c.topic: 0 for c in reader.connections}
            cost = []
            for conn, _, raw in reader.messages():
                counts[conn.topic] += 1
                if conn.topic == "/cost":
                    cost.append(reader.deserialize(raw, conn.msgtype).data)
        assert counts == {name: info.count for name, info in BagReader(bag).topics().items()}
        assert all(counts[topic] == result.observed.counts[topic] for topic in GRAPH_TOPICS)
        np.testing.assert_array_equal(cost, result.observed.series("cost"))


def test_lockstep_metadata_yaml_agrees_with_the_file_and_run_metadata_is_present(recorded_run):
    from mcap.reader import make_reader

    bag, result, overrides = recorded_run
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag / f"{bag.name}_0.mcap", "rb") as handle:
        summary = make_reader(handle).get_summary()
    stats = summary.statistics
    assert info["message_count"] == stats.message_count
    assert info["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time == 0
    assert info["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time
    by_topic = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    # every topic the recorder records (the table's), the real-time-only /u_stamped with none
    assert set(by_topic) == {topic.name for topic in TOPICS}
    assert by_topic["/u_stamped"]["message_count"] == 0
    for channel in summary.channels.values():
        entry = by_topic[channel.topic]
        assert entry["message_count"] == stats.channel_message_counts.get(channel.id, 0)
        assert entry["message_count"] == result.observed.counts.get(channel.topic, 0)
        assert entry["topic_metadata"]["type"] == {t.name: t.type for t in TOPICS}[channel.topic]
        offered = entry["topic_metadata"]["offered_qos_profiles"]
        assert offered == yaml.safe_load(channel.metadata["offered_qos_profiles"])
        # what the graph's publishers offer (read from discovery, as rosbag2 does)
        assert offered[0]["reliability"] == "reliable"
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    run = BagReader(bag).run_metadata()
    assert run["mode"] == "lockstep" and run["model"] == "physical"
    assert run["parameters"]["simulation.t_end"] == T_END and run["parameters"]["sample_time"] == 0.01
    assert run["git_revision"] and run["package_version"]


def test_summarize_of_the_lockstep_bag_reproduces_the_run_summary(recorded_run, tmp_path):
    from deadzone_es_ros.core.summary import summarize_series

    bag, result, overrides = recorded_run
    config = load_config([PHYSICAL], **overrides)
    observed = result.observed                      # the run's own summary, from what the graph published
    expected = summarize_series(observed.series("theta"), observed.series("delta_hat"), observed.series("cost"),
                                config.sample_time, config.seeker.cost_window, config.seeker.start_step,
                                observed.wall_time_s("/theta"))
    expected.update(model=config.plant.model, stopped_reason=None)
    out = tmp_path / "summary.json"
    proc = subprocess.run([os.path.join(BIN, "deadzone-es"), "summarize", str(bag), "--json", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(out.read_text())
    assert set(got) == set(expected)
    for key in expected:
        if key != "wall_time_s":
            assert got[key] == expected[key], key
    # wall_time_s: the span of /theta receipts as the recorder stored it (first to last /theta)
    theta = BagReader(bag).recording_metadata()["topics"]["/theta"]
    assert got["wall_time_s"] == (theta["last_wall_ns"] - theta["first_wall_ns"]) / 1e9


class FloatPublisher:
    """In-process publisher of increasing Float64 values 0, 1, 2, … on /theta and /u, paced at
    ``rate_hz`` (pacing only; nothing asserts the rate), in the graph's QoS but with a deep
    history, so a recorder stalled by a loaded machine still gets every sample."""

    def __init__(self, domain, rate_hz):
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64

        from deadzone_es_ros.ros.qos import topic_qos

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("test_publisher", context=self.context)
        self.pubs = [self.node.create_publisher(Float64, topic, topic_qos(topic, depth=10000))
                     for topic in ("/theta", "/u")]
        self.msg_type = Float64
        self.rate_hz = rate_hz
        self.sent = 0
        self._lock = threading.Lock()
        self._limit = 0
        self._more = threading.Condition(self._lock)
        self._closed = False
        self._thread = None

    def wait_matched(self, timeout=DEADLINE_S):
        deadline = time.monotonic() + timeout
        while any(p.get_subscription_count() < 1 for p in self.pubs):
            assert time.monotonic() < deadline, "recorder did not subscribe"
            time.sleep(0.02)

    def publish(self, count=None):
        """Publish ``count`` more values (None: until :meth:`close`); returns at once."""
        with self._more:
            self._limit = float("inf") if count is None else self.sent + count
            self._more.notify()
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()

    def pause(self) -> int:
        """Stop after the value being published; returns how many were sent."""
        with self._more:
            self._limit = self.sent
            return self.sent

    def _loop(self):
        start, paced = time.monotonic(), 0
        while True:
            with self._more:
                while not self._closed and self.sent >= self._limit:
                    self._more.wait()
                    start, paced = time.monotonic(), 0
                if self._closed:
                    return
                for pub in self.pubs:
                    pub.publish(self.msg_type(data=float(self.sent)))
                self.sent += 1
            paced += 1
            delay = start + paced / self.rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def close(self):
        with self._more:
            self._closed = True
            self._more.notify()
        if self._thread:
            self._thread.join()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def flushed(bag):
    """/theta and /u values in the part of the bag already on disk (the recorder still writes)."""
    try:
        return read_float_series(BagReader(bag), ["/theta", "/u"])
    except BagError:                                   # not created yet
        return {"/theta": [], "/u": []}


def wait_until_flushed(bag, count, recorder, timeout=DEADLINE_S):
    """Wait until the bag's on-disk prefix holds ``count`` values of /theta and of /u (the
    recorder's flush timer puts them there even when no more messages arrive); returns /theta's."""
    deadline = time.monotonic() + timeout
    while True:
        values = flushed(bag)
        if min(len(v) for v in values.values()) >= count:
            return values["/theta"]
        assert recorder.poll() is None, f"recorder exited early: {recorder.communicate()[0]}"
        assert time.monotonic() < deadline, \
            f"only {', '.join(f'{t}: {len(v)}' for t, v in values.items())} of {count} values reached '{bag}'"
        time.sleep(0.1)


def start_recorder(bag, domain, *params):
    cmd = [os.path.join(BIN, "recorder"), "--ros-args", "-p", f"bag_path:={bag}",
           "-p", "topics:=['/theta', '/u']", *params]
    return subprocess.Popen(cmd, env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)


def test_recorder_exits_0_on_sigterm_with_a_complete_bag(tmp_path):
    bag = tmp_path / "term"
    sent = 300
    publisher = FloatPublisher(SIGNAL_DOMAIN, 200.0)
    recorder = start_recorder(bag, SIGNAL_DOMAIN)
    try:
        publisher.wait_matched()
        publisher.publish(sent)
        wait_until_flushed(bag, sent, recorder)          # every sample received and on disk
        os.killpg(recorder.pid, signal.SIGTERM)
        out, _ = recorder.communicate(timeout=DEADLINE_S)
    finally:
        if recorder.poll() is None:
            os.killpg(recorder.pid, signal.SIGKILL)
            recorder.communicate()
        publisher.close()
    assert recorder.returncode == 0, out
    assert "Traceback" not in out and f"/theta: {sent} messages" in out and "/u: " in out
    reader = BagReader(bag)
    values = [m.decode().data for m in reader.messages(["/theta"])]
    assert reader.truncation is None and values == [float(k) for k in range(sent)]
    assert (bag / "metadata.yaml").is_file()
    assert {name: info.count for name, info in reader.topics().items()} == {"/theta": sent, "/u": sent}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_recorder_at_once_with_what_was_published_up_to_the_stop(tmp_path, signum):
    """A running graph is never quiet: the publisher goes on publishing through the stop. The
    signal is sent between two messages, once the recorder's readers hold (have acknowledged)
    all S sent so far; the recorder takes those, says it stopped, and records nothing published
    after it said so (P sent by then): S <= recorded <= P, a gap-free prefix, a complete bag."""
    from rclpy.duration import Duration

    bag = tmp_path / "stop"
    publisher = FloatPublisher(SIGNAL_DOMAIN, 200.0)
    recorder = start_recorder(bag, SIGNAL_DOMAIN)
    lines, said = [], {}
    stopped = threading.Event()

    def read_output():
        for line in recorder.stdout:
            lines.append(line)
            if "recording stopped" in line and not stopped.is_set():
                said["sent"] = publisher.sent          # published by the time it said it stopped
                stopped.set()

    reader = threading.Thread(target=read_output, daemon=True)
    reader.start()
    try:
        publisher.wait_matched()
        publisher.publish()                             # until close: through the stop and after it
        wait_until_flushed(bag, 100, recorder)
        with publisher._more:                          # between two messages (the loop publishes under it)
            assert all(pub.wait_for_all_acked(Duration(seconds=DEADLINE_S)) for pub in publisher.pubs)
            held = publisher.sent                       # every one of these is in the recorder's readers
            os.killpg(recorder.pid, signum)
        assert stopped.wait(DEADLINE_S) or recorder.poll() is not None
        recorder.wait(timeout=DEADLINE_S)
        reader.join(timeout=DEADLINE_S)
    finally:
        if recorder.poll() is None:
            os.killpg(recorder.pid, signal.SIGKILL)
            recorder.wait()
        publisher.close()
    out = "".join(lines)
    assert recorder.returncode == 0, out
    assert stopped.is_set(), f"the recorder did not say it stopped: {out}"
    assert "Traceback" not in out and f"{signal.Signals(signum).name}: recording stopped" in out
    reader_ = BagReader(bag)
    values = [m.decode().data for m in reader_.messages(["/theta"])]
    assert reader_.truncation is None and (bag / "metadata.yaml").is_file()
    assert values == [float(k) for k in range(len(values))]            # nothing lost up to the stop
    assert held <= len(values) <= said["sent"], (held, len(values), said["sent"])
    counts = {name: info.count for name, info in reader_.topics().items()}
    assert set(counts) == {"/theta", "/u"} and held <= counts["/u"] <= said["sent"]
    assert f"/theta: {len(values)} messages" in out
    stop = reader_.recording_metadata()["stop"]
    assert stop["signal"] == signal.Signals(signum).name and 0 <= stop["in_flight_taken"] <= sum(counts.values())


def test_sigkill_of_the_recorder_leaves_the_flushed_prefix_readable(tmp_path):
    """What the recorder flushed before a SIGKILL stays readable: first a pause in traffic (the
    flush timer alone must put every sample on disk), then a kill in mid-stream."""
    bag = tmp_path / "killed"
    publisher = FloatPublisher(KILL_DOMAIN, 200.0)
    recorder = start_recorder(bag, KILL_DOMAIN, "-p", "flush_period:=0.5")
    try:
        publisher.wait_matched()
        publisher.publish(200)
        assert wait_until_flushed(bag, 200, recorder) == [float(k) for k in range(200)]
        publisher.publish()                               # again, until the kill
        on_disk = len(wait_until_flushed(bag, 300, recorder))
        os.killpg(recorder.pid, signal.SIGKILL)
        recorder.communicate(timeout=DEADLINE_S)
        sent = publisher.pause()
    finally:
        if recorder.poll() is None:
            os.killpg(recorder.pid, signal.SIGKILL)
            recorder.communicate()
        publisher.close()
    reader = BagReader(bag)
    assert not (bag / "metadata.yaml").exists()
    values = [m.decode().data for m in reader.messages(["/theta"])]
    assert reader.truncation is not None
    assert f"truncated after {reader.truncation.messages} messages" in str(reader.truncation)
    assert values == [float(k) for k in range(len(values))]          # an intact prefix, in order
    assert on_disk <= len(values) <= sent                          # nothing flushed was lost
    print(f"SIGKILL: recovered {len(values)} of {sent} /theta messages sent before the publisher stopped")


@pytest.mark.parametrize("recorded_run", ["recorder process"], indirect=True)    # one bag is enough
def test_replayed_plant_outputs_drive_a_live_controller_and_extremum_seeker(recorded_run, tmp_path):
    """``replay --plant-outputs-only`` in place of the plant: the live seeker turns the recorded θ
    into exactly the recorded δ, the live controller answers the recorded measurements (in real
    time the newest it holds: one that waited behind another is taken into its estimate and
    counted as ``backlog_skipped``, as after a stall; replayed stamps are old, so any queue counts)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from deadzone_es_ros.ros.environment import REPORT_DIR_ENV

    bag, result, overrides = recorded_run
    env = {**ros_env(LIVE_DOMAIN), REPORT_DIR_ENV: str(tmp_path)}       # <node>.report.json at exit
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=LIVE_DOMAIN, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("live_listener", context=context)
    got = {"/u": [], "/delta": []}
    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    subs = {t: node.create_subscription(Float64, t, lambda m, t=t: got[t].append(m.data), qos) for t in got}
    # The listener is the live nodes' one observer (observers:=1): they publish nothing (δ(0)
    # above all) before it has matched every output. /u: one subscription stands in for the
    # replaced plant, one is the observer's.
    observing = [node.create_subscription(Float64, t, lambda m: None, qos)
                 for t in ("/u", "/excitation", "/delta_hat", "/cost", "/gradient")]
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    # stale_periods: a replay stalled by a loaded machine must not freeze the live seeker's adaptation
    params = ["--ros-args", "--params-file", PHYSICAL, "-p", "mode:=realtime", "-p", "observers:=1",
              "-p", f"match_timeout:={DEADLINE_S}", "-p", "extremum_seeker.stale_periods:=1000000"]
    for name, value in overrides.items():
        params += ["-p", f"{name}:={value}"]
    live = [subprocess.Popen([os.path.join(BIN, name), *params], env=env, start_new_session=True,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for name in ("controller", "extremum_seeker")]
    steps = int(round(T_END / 0.01))
    try:
        deadline = time.monotonic() + DEADLINE_S
        while any(s.get_publisher_count() < 1 for s in subs.values()):   # both nodes up and matched
            assert time.monotonic() < deadline, "live nodes did not come up"
            executor.spin_once(timeout_sec=0.05)
        while not got["/delta"]:          # the seeker's δ(0) is out: the controller can answer from step 0
            assert time.monotonic() < deadline, "the live seeker published no δ(0)"
            executor.spin_once(timeout_sec=0.05)
        player = subprocess.Popen([os.path.join(BIN, "deadzone-es"), "replay", str(bag), "--plant-outputs-only", "--rate", "1",
                                   "--wait-for-subscribers", "1"], env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        while player.poll() is None:
            assert time.monotonic() < deadline + T_END, "replay did not finish"
            executor.spin_once(timeout_sec=0.05)
        assert player.returncode == 0, player.stderr.read()
        # the answers to the last replayed samples: wait for them, however slow the machine (every
        # δ; u until none has come for a second: the controller may have taken some unanswered)
        last_u, quiet_since = -1, time.monotonic()
        while len(got["/delta"]) < steps + 1 or time.monotonic() - quiet_since < 1.0:
            assert time.monotonic() < deadline + T_END, f"live nodes answered {len(got['/u'])} u, {len(got['/delta'])} δ"
            executor.spin_once(timeout_sec=0.05)
            if len(got["/u"]) != last_u:
                last_u, quiet_since = len(got["/u"]), time.monotonic()
    finally:
        for proc in live:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        codes = [proc.wait(timeout=DEADLINE_S) for proc in live]
        del observing
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    logs = [proc.stdout.read() for proc in live]
    assert codes == [0, 0], logs
    recorded_delta = [m.decode().data for m in BagReader(bag).messages(["/delta"])]
    assert got["/delta"] == recorded_delta[:len(got["/delta"])] and len(got["/delta"]) == steps + 1
    # real-time controller: u(0) once it holds δ(0), then one u per replayed measurement or the
    # measurement taken unanswered behind it (δ(0) reaching it only after measurement(0) would
    # leave that one unanswered)
    skipped = json.loads((tmp_path / "controller.report.json").read_text())["backlog_skipped"]
    assert steps <= len(got["/u"]) + skipped <= steps + 1 and np.all(np.isfinite(got["/u"]))


@pytest.mark.parametrize("value", ["30", "-1", "'ten'"])
def test_a_recorder_nice_out_of_range_is_one_line_and_exit_2(tmp_path, value):
    recorder = start_recorder(tmp_path / "bag", SIGNAL_DOMAIN, "-p", f"nice:={value}")
    out, _ = recorder.communicate(timeout=60)
    assert recorder.returncode == 2, out
    assert "parameter 'nice'" in out and "Traceback" not in out


@pytest.mark.parametrize("given, suggestion", [("bag_pth", "bag_path"), ("topic", "topics"),
                                               ("flush_perod", "flush_period")])
def test_an_unknown_recorder_parameter_is_refused_in_one_line_with_did_you_mean(tmp_path, given, suggestion):
    cmd = [os.path.join(BIN, "recorder"), "--ros-args", "-p", f"{given}:={tmp_path / 'bag'}"]
    done = subprocess.run(cmd, env=ros_env(SIGNAL_DOMAIN), capture_output=True, text=True, cwd=tmp_path,
                          timeout=60)
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert lines == [f"recorder: error: parameter '{given}' is unknown (did you mean '{suggestion}'?); "
                     "the recorder's parameters: bag_path, topics, run_metadata, flush_period, nice"]
    assert os.listdir(tmp_path) == []                   # no ./rosbag2_<date> recorded instead


def test_a_recorder_accepts_the_graphs_parameter_file(tmp_path):
    """One file for the whole graph (a ``/**:`` section): its parameters are the nodes', not typos."""
    recorder = start_recorder(tmp_path / "bag", SIGNAL_DOMAIN, "--params-file", PHYSICAL)
    try:
        deadline = time.monotonic() + DEADLINE_S
        while not (tmp_path / "bag").exists():          # it got as far as creating its bag
            assert recorder.poll() is None, recorder.communicate()[0]
            assert time.monotonic() < deadline, "the recorder created no bag"
            time.sleep(0.05)
    finally:
        os.killpg(recorder.pid, signal.SIGINT)
        out, _ = recorder.communicate(timeout=DEADLINE_S)
    assert recorder.returncode == 0, out


def test_a_recorder_with_nice_runs_every_thread_at_that_nice_value(tmp_path):
    import time as _time

    recorder = start_recorder(tmp_path / "bag", SIGNAL_DOMAIN, "-p", "nice:=7")
    try:
        deadline = _time.monotonic() + 60
        values: set = set()
        while _time.monotonic() < deadline:
            try:
                tids = os.listdir(f"/proc/{recorder.pid}/task")
                values = {os.getpriority(os.PRIO_PROCESS, int(t)) for t in tids}
            except (FileNotFoundError, ProcessLookupError):
                values = set()
            if values == {7}:
                break
            _time.sleep(0.2)
        assert values == {7}, values
    finally:
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.communicate(timeout=60)
