"""``recorder``: record graph topics into a rosbag2/MCAP bag (:mod:`deadzone_es_ros.io.bag`).

Like ``ros2 bag record -s mcap``: subscriptions take the serialized CDR bytes (``raw=True``)
and write them as received; ``log_time`` = receive time and ``publish_time`` = the DDS source
timestamp. With ``use_sim_time`` both are the simulated time (the last /clock received, t_k),
as ``ros2 bag record --use-sim-time`` stamps them, so the bag replays at the experiment's rate.

Parameters: ``bag_path`` (directory to create; default ``rosbag2_<date-time>``), ``topics``
(default: every graph topic, /clock included), ``run_metadata`` (JSON object stored as the
``deadzone_es_ros.run`` record), ``flush_period`` (s; at most this much is lost on SIGKILL),
``nice`` (0-19: every thread of the recorder below the control loop's; real-time runs use 10),
``use_sim_time``. SIGINT/SIGTERM close the bag (summary, indexes, metadata.yaml) and exit 0.
In lockstep the graph nodes wait for ``observers`` extra subscribers: this node is one.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.executors import ExternalShutdownException  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from ...core.errors import ConfigError  # noqa: E402
from ...core.parameters import check_parameters  # noqa: E402
from ...core.topology import BY_NAME, TOPICS  # noqa: E402
from ...io.bag import (RECORDING_METADATA_NAME, BagError, BagWriter, message_definition,  # noqa: E402
                       qos_profile, run_metadata_for, topic_profiles, type_description_hash)
from ...io.cdr import clock_stamp_ns  # noqa: E402
from ...io.parameter_files import load_parameter_files  # noqa: E402
from ..environment import RECORDER_PROGRESS_FILE, REPORT_DIR_ENV  # noqa: E402
from ..executor import RCLError, make_executor  # noqa: E402
from ..guards import SequenceTracker, sequence_number  # noqa: E402
from ..message_types import UnknownMessageType, message_class  # noqa: E402
from ..qos import topic_qos  # noqa: E402

#: Every graph topic (topology table, /clock included): the default and the allowed ``topics``.
RECORDABLE_TOPICS: tuple[str, ...] = tuple(topic.name for topic in TOPICS)
#: Reader history depth: deeper than the publishers' 100 (depth is local, not part of QoS
#: matching), so a recorder that falls behind a fast lockstep run for a while loses nothing.
#: Every other policy is the topic's QoS of the topology table (all RELIABLE, /clock too, so
#: every tick is recorded: recorded count = published count for every topic).
READER_DEPTH = 10000
#: After SIGINT/SIGTERM: at most this many seconds taking what is already queued (a recorder
#: starved by a busy host may be thousands of messages behind); it stops after 0.5 s without one.
DRAIN_S = 30.0


def _duration_ns(duration) -> int:
    return int(getattr(duration, "nanoseconds", 0))


def offered_qos_dict(profile) -> dict:
    """A publisher's offered rclpy QoSProfile in the rosbag2 v9 form."""
    def name(policy) -> str:
        return policy.name.lower() if hasattr(policy, "name") else str(policy).lower()

    def duration(value):
        ns = _duration_ns(value)
        return None if ns <= 0 or ns >= 2**63 - 1 else ns

    return qos_profile(reliability=name(profile.reliability), durability=name(profile.durability),
                       history=name(profile.history), depth=profile.depth,
                       deadline_ns=duration(profile.deadline), lifespan_ns=duration(profile.lifespan),
                       liveliness=name(profile.liveliness),
                       liveliness_lease_ns=duration(profile.liveliness_lease_duration),
                       avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def complete_run_metadata(run: dict) -> dict:
    """Make the run record self-contained: the flat ``parameters`` (loaded from ``param_files``
    + ``overrides`` when only those are given) with every parameter's effective value (defaults
    filled in, old names renamed: the bag does not depend on later defaults), model, seed,
    package version, git revision. Parameters that do not validate are stored as given (the
    graph's nodes refuse them and say why)."""
    given = dict(run)
    params = given.get("parameters")
    if params is None and (given.get("param_files") is not None or given.get("overrides")):
        # param_files [] (a run from the thesis defaults and command-line overrides) counts too
        try:
            params = load_parameter_files(given["param_files"])
        except ConfigError as exc:
            raise BagError(f"parameter 'run_metadata': {exc}") from None
        params.update(given.get("overrides") or {})
    if params is None:
        return given
    try:
        params = check_parameters(params)
    except ConfigError:
        pass
    given.pop("parameters", None)
    mode = given.pop("mode", "unknown")
    return run_metadata_for(params, mode, **given)


@dataclass
class TopicStats:
    """Per-topic reception statistics (real time); sequence gaps as :class:`SequenceTracker`
    counts them (the package's one definition)."""

    first_wall_ns: int | None = None
    last_wall_ns: int | None = None
    max_gap_ns: int = 0
    sequence: SequenceTracker = field(default_factory=SequenceTracker)

    @property
    def count(self) -> int:
        return self.sequence.count

    @property
    def sequence_gaps(self) -> int:
        """Publication sequence numbers skipped (messages lost upstream)."""
        return self.sequence.lost

    def on_message(self, wall_ns: int, sequence: int | None) -> None:
        if self.last_wall_ns is not None:
            self.max_gap_ns = max(self.max_gap_ns, wall_ns - self.last_wall_ns)
        else:
            self.first_wall_ns = wall_ns
        self.last_wall_ns = wall_ns
        self.sequence.register(sequence)


class RecordingFailed(Exception):
    """Writing the bag failed (a full disk, a removed directory): recording stops at once."""


class Recorder(Node):
    """Subscribe to the requested topics and append every message to the bag.

    Composed in ``graph_container`` (``--record``) it is constructed with ``bag_path``,
    ``run_metadata`` and ``sim_time`` (stamps from the recorded /clock, not from a /clock
    subscription of its own) instead of those parameters; with the container's
    ``intra_process`` bus it records each composed publisher's message inside its ``publish()``
    (serialised here: the same CDR bytes DDS carries), so nothing is in flight at a stop, and a
    failed write stops the recording with one line while the graph goes on.
    """

    def __init__(self, intra_process=None, bag_path: str | None = None, run_metadata: dict | None = None,
                 sim_time: bool | None = None):
        super().__init__("recorder")
        self.composed = bag_path is not None
        from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

        default_path = time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        described = lambda text, **extra: ParameterDescriptor(description=text, read_only=True, **extra)  # noqa: E731
        self.declare_parameter("bag_path", default_path, described(
            "bag directory to create (rosbag2 layout: metadata.yaml + <dir>_0.mcap); must not exist"))
        self.declare_parameter("topics", list(RECORDABLE_TOPICS), described(
            f"topics to record, a subset of: {', '.join(RECORDABLE_TOPICS)}"))
        self.declare_parameter("run_metadata", "", described(
            "JSON object stored as the bag's 'deadzone_es_ros.run' metadata record"))
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        try:
            self.declare_parameter("flush_period", 0.5, described(
                "seconds between chunk flushes: what a SIGKILL can lose at most",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0, step=0.0)]))
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise BagError(f"parameter 'flush_period': must be a number of seconds in [0.01, 60] ({exc})") from None
        from rcl_interfaces.msg import IntegerRange

        try:
            self.declare_parameter("nice", 0, described(
                "nice value (0-19) of every thread of the recorder: above 0 the control loop's processes "
                "get the CPU first and the recorder catches up from its queues (deadzone-es run --mode "
                "realtime uses 10)", integer_range=[IntegerRange(from_value=0, to_value=19, step=1)]))
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise BagError(f"parameter 'nice': must be an integer in [0, 19] ({exc})") from None
        nice = self.get_parameter("nice").value
        if not isinstance(nice, int) or not 0 <= nice <= 19:
            raise BagError(f"parameter 'nice': must be an integer in [0, 19], got {nice!r}")
        if nice and self.composed:
            raise BagError("parameter 'nice': a recorder composed with the graph's nodes cannot lower "
                           "its own threads (they are theirs too)")
        if nice:
            from ..realtime import lower_priority

            self.get_logger().info(lower_priority(nice))
        bag_path = bag_path or self.get_parameter("bag_path").value or default_path
        topics = list(self.get_parameter("topics").value or RECORDABLE_TOPICS)
        flush_period = float(self.get_parameter("flush_period").value)
        if flush_period <= 0:
            raise BagError(f"parameter 'flush_period' must be > 0, got {flush_period}")
        unknown = [t for t in topics if t not in BY_NAME]
        if unknown:
            raise BagError(f"parameter 'topics': {', '.join(unknown)} not graph topics "
                           f"({', '.join(RECORDABLE_TOPICS)})")
        if self.composed and not sim_time:
            raise BagError("a recorder composed with the graph's nodes needs mode lockstep: in real time it "
                           "runs as a process of its own, below the loop's priority")
        if self.composed and "/clock" not in topics:
            raise BagError("parameter 'topics': a recorder composed with the graph's nodes stamps messages "
                           "with the /clock it records: keep /clock")
        try:
            classes = {topic: message_class(BY_NAME[topic].type) for topic in topics}
        except UnknownMessageType as exc:
            raise BagError(f"parameter 'topics': {exc}") from None
        # schemas now, not in the first message's callback (and an unknown type fails here)
        self._definitions = {topic: message_definition(BY_NAME[topic].type) for topic in topics}
        run_text = self.get_parameter("run_metadata").value
        run = dict(run_metadata) if run_metadata is not None else None
        if run is None and run_text:
            try:
                run = json.loads(run_text)
            except ValueError as exc:
                raise BagError(f"parameter 'run_metadata' is not JSON: {exc}") from None
            if not isinstance(run, dict):
                raise BagError("parameter 'run_metadata' must be a JSON object")
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value) if sim_time is None else bool(sim_time)
        if run is not None:
            run = complete_run_metadata(run)
        self.bag = BagWriter(bag_path, flush_period_s=flush_period)
        if run is not None:
            self.bag.set_run_metadata(run)
        self.stats = {topic: TopicStats() for topic in topics}
        self.received = 0
        self.failure: str | None = None
        self._sim_now_ns: int | None = None
        self._recording_subscriptions = []
        for topic in topics:     # namespace-relative (``-r __ns:=/robot1`` records /robot1/theta …)
            qos = topic_qos(topic, depth=READER_DEPTH)
            tapped = (intra_process.create_recording(self, classes[topic], BY_NAME[topic], self._tap_for(topic), qos)
                      if intra_process is not None else None)
            self._recording_subscriptions.append(tapped or self.create_subscription(
                classes[topic], BY_NAME[topic].relative, self._callback_for(topic), qos, raw=True))
        #: table name -> the full name recorded in the bag
        self.full_names = {topic: sub.topic_name for topic, sub in zip(topics, self._recording_subscriptions)}
        self._flush_timer = self.create_timer(flush_period / 2, self._flush,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {len(topics)} topics to '{self.bag.path}'"
                               f"{' (simulated time)' if self.use_sim_time else ''}")

    def _callback_for(self, topic: str):
        def callback(data, info):       # two required arguments: rclpy then passes MessageInfo
            self.on_message(topic, data, info)
        return callback

    def _tap_for(self, topic: str):
        """Composed, intra-process: record a message object a composed publisher is publishing."""
        from rclpy.serialization import serialize_message

        def tap(msg, info):
            if self.failure is None:
                try:
                    self.on_message(topic, serialize_message(msg), info)
                except RecordingFailed:
                    self._say_failure()
        return tap

    def _say_failure(self) -> None:
        """Composed: a failed write ends the recording, not the graph's nodes (one line)."""
        print(f"recorder: error: {self.failure}", file=sys.stderr, flush=True)
        self._report_progress()

    # -- composed in graph_container: the life cycle of lifecycle.run_nodes --------------------
    def start(self, executor) -> None:
        """Nothing to wait for: the graph's publishers wait for this node's subscriptions."""

    def finish(self) -> None:
        """Close the bag (the container is stopping); a failure is one line and the report's."""
        try:
            self.close()
        except BagError as exc:
            self.failure = self.failure or f"closing bag '{self.bag.path}' failed: {exc}"
            self._say_failure()

    def report(self) -> dict:
        return {"received": self.received, "failure": self.failure}

    def _register(self, topic: str, query_graph: bool = True) -> None:
        """Create the bag topic with the QoS and type hash its publishers offer (as rosbag2 does)."""
        type_name = BY_NAME[topic].type
        full = self.full_names[topic]
        offers = self.get_publishers_info_by_topic(full) if query_graph else []
        profiles = [offered_qos_dict(info.qos_profile) for info in offers]
        hashes = {str(info.topic_type_hash) for info in offers}
        digest = hashes.pop() if len(hashes) == 1 else type_description_hash(type_name)
        if digest.startswith("RIHS-1") or set(digest.partition("_")[2]) <= {"0"}:
            digest = type_description_hash(type_name)
        if not profiles:
            profiles = topic_profiles(topic)     # what the graph's publishers offer (topology table)
        self.bag.add_topic(full, type_name, profiles, digest, definition=self._definitions[topic])

    def _flush(self) -> None:
        if self.failure is not None:
            return
        try:
            self.bag.flush()
        except OSError as exc:
            try:
                self._fail(exc)
            except RecordingFailed:
                if not self.composed:
                    raise
                self._say_failure()
                return
        self._report_progress()

    def _report_progress(self) -> None:
        """``{topic: received}`` for an orchestrator (``$DEADZONE_ES_REPORT_DIR``), atomically."""
        directory = os.environ.get(REPORT_DIR_ENV)
        if not directory:
            return
        path = os.path.join(directory, RECORDER_PROGRESS_FILE)
        try:
            progress = {topic: s.count for topic, s in self.stats.items()}
            if self.failure is not None:
                progress["failure"] = self.failure      # an orchestrator stops waiting for the rest
            with open(path + ".tmp", "w", encoding="utf-8") as handle:
                json.dump(progress, handle)
            os.replace(path + ".tmp", path)
        except OSError:
            pass                        # progress is a courtesy; the bag is what matters

    def _fail(self, exc: OSError) -> None:
        self.failure = (f"writing bag '{self.bag.path}' failed after {self.received} messages: "
                        f"{exc.strerror or exc}; recording stopped, the flushed part stays readable")
        self.bag.abandon()
        raise RecordingFailed(self.failure)

    def on_message(self, topic: str, data: bytes, info: dict | None) -> None:
        wall_ns = time.time_ns()
        if not self.bag.has_topic(self.full_names[topic]):
            self._register(topic)
        sequence = sequence_number(info)
        if self.use_sim_time:
            if topic == "/clock":
                self._sim_now_ns = clock_stamp_ns(data)
            now = self._sim_now_ns if self._sim_now_ns is not None else self.get_clock().now().nanoseconds
            log_time = publish_time = now
        else:
            log_time = (info or {}).get("received_timestamp") or wall_ns
            publish_time = (info or {}).get("source_timestamp") or log_time
        try:
            self.bag.write(self.full_names[topic], data, log_time, publish_time, sequence or 0)
        except OSError as exc:
            self._fail(exc)
        self.received += 1
        self.stats[topic].on_message(wall_ns, sequence)

    def close(self) -> None:
        """Register silent topics, store the reception report and close the bag."""
        if self.bag.closed:
            return
        for topic in self.stats:
            if not self.bag.has_topic(self.full_names[topic]):
                self._register(topic, query_graph=False)   # the context may already be shut down
        firsts = [s.first_wall_ns for s in self.stats.values() if s.first_wall_ns is not None]
        lasts = [s.last_wall_ns for s in self.stats.values() if s.last_wall_ns is not None]
        report = {topic: {"count": s.count, "max_gap_ms": round(s.max_gap_ns / 1e6, 3),
                          "sequence_gaps": s.sequence_gaps, "first_wall_ns": s.first_wall_ns,
                          "last_wall_ns": s.last_wall_ns} for topic, s in self.stats.items()}
        try:
            self.bag.add_metadata(RECORDING_METADATA_NAME, {
                "topics": report,
                "first_message_wall_ns": min(firsts) if firsts else None,
                "last_message_wall_ns": max(lasts) if lasts else None,
                "use_sim_time": self.use_sim_time,
            })
        except BagError:
            self.bag.abandon()               # the disk failed: the flushed part stays readable
            raise
        info = self.bag.close()              # BagError when the disk fails now
        span = (max(lasts) - min(firsts)) / 1e9 if firsts else 0.0
        lines = [f"closed bag '{self.bag.path}': {info['message_count']} messages, {span:.2f} s wall time"
                 + (f", {info['message_count'] / span:.0f} msg/s" if span > 0 else "")]
        for topic, entry in report.items():
            lines.append(f"  {topic}: {entry['count']} messages, max gap {entry['max_gap_ms']:.1f} ms, "
                         f"{entry['sequence_gaps']} lost (sequence gaps)")
        # stderr, not the logger: after SIGINT/SIGTERM the context (and /rosout) is already shut down.
        print("[recorder] " + "\n".join(lines), file=sys.stderr, flush=True)


def spin_until_signalled(node: Recorder, drain_s: float = DRAIN_S, quiet_s: float = 0.5) -> None:
    """Spin until SIGINT/SIGTERM, then keep taking what is already queued (at most ``drain_s``,
    stopping after ``quiet_s`` without a message): messages the graph published just before
    it was signalled together with the recorder still reach the bag."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    executor = make_executor(node.context, drain=True)
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
    deadline = time.monotonic() + drain_s
    last_count, last_change = node.received, time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - last_change < quiet_s:
        executor.spin_once(timeout_sec=0.02)
        if node.received != last_count:
            last_count, last_change = node.received, time.monotonic()
    executor.remove_node(node)


def main(args=None) -> int:
    # Our own SIGINT/SIGTERM handlers (not rclpy's): the context must stay up to drain the queues.
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:                       # e.g. a -p value that is not valid YAML
        print(f"recorder: error: bad ROS arguments: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    node = None
    status = 0
    try:
        node = Recorder()
        spin_until_signalled(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BagError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        status = 2
    except RecordingFailed as exc:
        print(f"recorder: error: {exc}", file=sys.stderr, flush=True)
        status = 1
    finally:
        if node is not None:
            try:
                node.close()
            except BagError as exc:
                print(f"recorder: error: {exc}", file=sys.stderr)
                status = 1
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())


HELP = __doc__
