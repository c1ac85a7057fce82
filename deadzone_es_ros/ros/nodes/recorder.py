"""``recorder``: record graph topics into a rosbag2/MCAP bag (:mod:`deadzone_es_ros.io.bag`).

Like ``ros2 bag record -s mcap``: subscriptions take the serialized CDR bytes (``raw=True``)
and write them as received; ``log_time`` = receive time and ``publish_time`` = the DDS source
timestamp. With ``use_sim_time`` both are the simulated time (the last /clock received, t_k),
as ``ros2 bag record --use-sim-time`` stamps them, so the bag replays at the experiment's rate.

Parameters: ``bag_path`` (directory to create; default ``rosbag2_<date-time>``), ``topics``
(default: every graph topic, /clock included), ``run_metadata`` (JSON object stored as the
``deadzone_es_ros.run`` record), ``flush_period`` (s; at most this much is lost on SIGKILL),
``nice`` (0-19: every thread of the recorder below the control loop's; real-time runs use 10),
``use_sim_time``. A name that is neither one of these nor a graph node's parameter is refused
(one line with "did you mean", exit 2), as the graph's nodes refuse theirs.

Without ``run_metadata`` (``ros2 run deadzone_es_ros recorder``, ``graph_container --record``)
the run record is read from the graph itself: each of ``plant``, ``controller`` and
``extremum_seeker`` in the recorder's namespace is asked for its parameters through its
parameter services (``list_parameters`` + ``get_parameters``, as ``ros2 param dump`` does) once
it is up; composed in ``graph_container`` the nodes' parameters are read directly. A parameter
two nodes hold with different values is listed in the record's ``parameter_conflicts`` (and
``deadzone-es summarize``/``plot`` say so). So every bag of the graph summarises and plots.

SIGINT/SIGTERM (like ``ros2 bag record``): stop at once, take what the DDS readers already hold
(messages received but not yet handed to the recorder) and what is still arriving of the
messages published before the signal (DDS source timestamp; at most 0.5 s), close the bag
(summary, indexes, metadata.yaml) and exit 0; messages published after the stop are not recorded. In lockstep the
graph nodes wait for ``observers`` extra subscribers: this node is one.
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
from ...core.parameters import SPECS, check_parameters  # noqa: E402
from ...core.topology import BY_NAME, TOPICS  # noqa: E402
from ...io.bag import (RECORDING_METADATA_NAME, BagError, BagWriter, describe_conflicts,  # noqa: E402
                       git_revision, message_definition, qos_profile, run_metadata_for, run_metadata_from_nodes,
                       topic_profiles, type_description_hash)
from ...io.bag.provenance import GRAPH_NODES  # noqa: E402
from ...io.cdr import clock_stamp_ns  # noqa: E402
from ...io.parameter_files import load_parameter_files  # noqa: E402
from ..environment import RECORDER_PROGRESS_FILE, REPORT_DIR_ENV, exit_with_parent  # noqa: E402
from ..executor import RCLError, make_executor, take_queued  # noqa: E402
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
#: The recorder's own parameters (every other name must be a graph node's: see unknown_parameters).
RECORDER_PARAMETERS = ("bag_path", "topics", "run_metadata", "flush_period", "nice")
#: Seconds between two looks at the graph's nodes for their parameters (steady clock).
PARAMETER_POLL_S = 0.2
#: After SIGINT/SIGTERM: messages published before the stop (DDS source timestamp) that are still
#: arriving (a recorder behind a loaded host) are taken until none has come for IN_FLIGHT_QUIET_S,
#: at most IN_FLIGHT_CAP_S; those published after it are not recorded, so a running graph (never
#: quiet) does not hold the stop up.
IN_FLIGHT_QUIET_S = 0.1
IN_FLIGHT_CAP_S = 0.5


def unknown_parameters(node: Node) -> list[str]:
    """Names given to the recorder (``-p``, parameter files) that neither it nor any node of the
    package declares (:func:`..parameters.unknown_overrides`, the nodes' rule): typos
    (``bag_pth``), or names of another package. A graph parameter is accepted (one parameter
    file with a ``/**:`` section serves the whole graph)."""
    from ..parameters import unknown_overrides

    return [name for name in unknown_overrides(node) if name not in RECORDER_PARAMETERS]


def unknown_parameter_error(unknown: list[str]) -> BagError:
    import difflib

    close = difflib.get_close_matches(unknown[0], [*RECORDER_PARAMETERS, *SPECS], n=1)
    return BagError(f"parameter '{unknown[0]}' is unknown" + (f" (did you mean '{close[0]}'?)" if close else "")
                    + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else "")
                    + f"; the recorder's parameters: {', '.join(RECORDER_PARAMETERS)}")


class ParameterQuery:
    """All parameters of one remote node through its parameter services, without blocking:
    :meth:`poll` (from a timer) sends ``list_parameters`` once the services are up, then
    ``get_parameters`` of every name listed; ``values`` is the result (None until then)."""

    def __init__(self, node: Node, remote: str):
        from rclpy.parameter_client import AsyncParameterClient

        self.remote = remote
        self.client = AsyncParameterClient(node, remote)
        self.names: list[str] | None = None
        self.values: dict | None = None
        self._future = None

    def poll(self) -> bool:
        """Advance the query; True once ``values`` holds the node's parameters."""
        from rclpy.parameter import parameter_value_to_python

        if self.values is not None:
            return True
        if self._future is None:
            if not self.client.services_are_ready():
                return False
            self._future = (self.client.list_parameters() if self.names is None
                            else self.client.get_parameters(self.names))
            return False
        if not self._future.done():
            return False
        result, self._future = self._future.result(), None
        if result is None:                       # failed: ask again at the next poll
            return False
        if self.names is None:
            self.names = sorted(result.result.names)
            return False
        self.values = {name: parameter_value_to_python(value) for name, value in zip(self.names, result.values)}
        return True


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
                 sim_time: bool | None = None, graph_nodes: dict | None = None):
        super().__init__("recorder")
        self.composed = bag_path is not None
        unknown = unknown_parameters(self)
        if unknown:                          # before anything is created: a typo records nowhere
            raise unknown_parameter_error(unknown)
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
        #: node name -> its parameters as read from the graph (None: not read yet); only without a run record
        self.node_parameters: dict[str, dict | None] = {}
        self._queries: dict[str, ParameterQuery] = {}
        self._parameters_source = "the nodes' parameter services"
        self.stopped_by: str | None = None          # the signal that stopped a standalone recorder
        self.stop_wall_ns: int | None = None        # ... and when: what was published later is not recorded
        self.in_flight_taken = 0
        self.dropped_after_stop = 0
        self._given_parameters = (run or {}).get("parameters") if run is not None else None
        self._told_complete = False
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
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(flush_period / 2, self._flush, clock=steady)
        self._query_timer = None
        if run is None:          # the record is made at the stop: ask git now, not then
            threading.Thread(target=git_revision, name="git-revision", daemon=True).start()
        if run is None and graph_nodes is not None:      # composed: the nodes are objects of this process
            self._parameters_source = "the composed nodes"
            self.node_parameters = {name: {key: param.value for key, param in node.get_parameters_by_prefix("").items()}
                                    for name, node in graph_nodes.items()}
        elif run is None:
            prefix = self.get_namespace().rstrip("/")
            self.node_parameters = {name: None for name in GRAPH_NODES}
            self._queries = {name: ParameterQuery(self, f"{prefix}/{name}") for name in GRAPH_NODES}
            self._query_timer = self.create_timer(PARAMETER_POLL_S, self._query_nodes, clock=steady)
        self.get_logger().info(f"recording {len(topics)} topics to '{self.bag.path}'"
                               f"{' (simulated time)' if self.use_sim_time else ''}")

    def _query_nodes(self) -> None:
        """Timer: advance the parameter queries of the nodes not read yet; stop once all are."""
        for name, query in list(self._queries.items()):
            if query.poll():
                self.node_parameters[name] = query.values
                del self._queries[name]
                self.get_logger().info(f"read {len(query.values)} parameters of {query.remote}")
        if not self._queries and self._query_timer is not None:
            self._query_timer.cancel()

    def graph_run_metadata(self) -> dict | None:
        """The run record read from the graph's nodes (None: none answered, or a record was given)."""
        if not self.node_parameters:
            return None
        return run_metadata_from_nodes(self.node_parameters, self.get_namespace(), self._parameters_source)

    def take_in_flight(self) -> int:
        """At a stop: record what the DDS readers already hold (received, not yet taken), at most
        one reader history each, without waiting for more. Returns how many were handled."""
        taken = 0
        for sub in self._recording_subscriptions:
            if hasattr(sub, "handle") and hasattr(sub, "msg_type"):     # an intra-process tap holds nothing
                taken += take_queued(sub, drain=True, limit=READER_DEPTH)
        return taken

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
        if self.stop_wall_ns is not None:       # stopping: only what was published before the stop
            source_ns = (info or {}).get("source_timestamp")
            if source_ns and source_ns > self.stop_wall_ns:
                self.dropped_after_stop += 1
                return
            self.in_flight_taken += 1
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
        if topic == "/theta" and not self._told_complete:
            self._say_if_complete()

    def run_steps(self) -> int | None:
        """The N steps of a lockstep run (its parameters: given, or the plant's), else None."""
        from ...core.config import steps_for

        params = self._given_parameters if self._given_parameters is not None else self.node_parameters.get("plant")
        try:
            if not params or params.get("mode", "lockstep") != "lockstep":
                return None
            return steps_for(float(params["simulation.t_end"]), float(params.get("sample_time", 0.01)))
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return None

    def _say_if_complete(self) -> None:
        """Lockstep: one line once every step's θ is in the bag (a recorder behind a loaded host can
        trail the plant's "experiment complete" by seconds: stop it after this line)."""
        steps = self.run_steps()
        if steps is not None and self.stats["/theta"].count >= steps:
            self._told_complete = True
            self.get_logger().info(f"all {steps} steps of the run recorded (/theta): the recording can be stopped")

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
        run = self.graph_run_metadata()
        notes = []
        if run is not None:
            if run["parameter_conflicts"]:
                notes.append(f"the graph's nodes disagree on {describe_conflicts(run['parameter_conflicts'])}: "
                             f"the run record takes the first node's value (plant, controller, extremum_seeker)")
            if run["missing_nodes"]:
                notes.append(f"no parameters from {', '.join(run['missing_nodes'])} (not up, or not answering)")
        elif self.node_parameters:
            notes.append("no parameters from any of the graph's nodes: the bag has no run record "
                         "(deadzone-es summarize/plot need one; give run_metadata)")
        recording = {
            "topics": report,
            "first_message_wall_ns": min(firsts) if firsts else None,
            "last_message_wall_ns": max(lasts) if lasts else None,
            "use_sim_time": self.use_sim_time,
        }
        if self.stopped_by is not None:
            recording["stop"] = {"signal": self.stopped_by, "wall_ns": self.stop_wall_ns,
                                 "in_flight_taken": self.in_flight_taken,
                                 "published_after_stop_not_recorded": self.dropped_after_stop}
        try:
            if run is not None:
                self.bag.set_run_metadata(run)
            self.bag.add_metadata(RECORDING_METADATA_NAME, recording)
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
        lines += [f"  warning: {note}" for note in notes]
        # stderr, not the logger: after SIGINT/SIGTERM the context (and /rosout) is already shut down.
        print("[recorder] " + "\n".join(lines), file=sys.stderr, flush=True)


def spin_until_signalled(node: Recorder, quiet_s: float = IN_FLIGHT_QUIET_S, cap_s: float = IN_FLIGHT_CAP_S) -> str:
    """Spin until SIGINT/SIGTERM, then stop as ``ros2 bag record`` does, at once: take what the
    DDS readers already hold and what is still arriving of the messages published before the
    signal (their DDS source timestamp; until none has come for ``quiet_s``, at most ``cap_s``);
    a message published after it is not recorded. Returns the signal's name; says on stderr
    that the recording stopped and how many messages it took in flight."""
    stop = threading.Event()
    received: list[tuple[str, int]] = []

    def on_signal(signum, _frame):
        if not received:
            received.append((signal.Signals(signum).name, time.time_ns()))
        stop.set()

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    executor = make_executor(node.context, drain=True)
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        node.stopped_by, node.stop_wall_ns = received[0]
        node.take_in_flight()
        start = last = time.monotonic()
        while time.monotonic() - last < quiet_s and time.monotonic() - start < cap_s:
            before = node.in_flight_taken
            executor.spin_once(timeout_sec=quiet_s / 4)
            if node.in_flight_taken != before:
                last = time.monotonic()
    finally:
        executor.remove_node(node)
    print(f"[recorder] {node.stopped_by}: recording stopped after {node.received} messages "
          f"({node.in_flight_taken} taken in flight); closing the bag", file=sys.stderr, flush=True)
    return node.stopped_by


def main(args=None) -> int:
    exit_with_parent()        # started by an orchestrator (DEADZONE_ES_PARENT_PID): end when it is gone
    # Our own SIGINT/SIGTERM handlers (not rclpy's): the context must stay up to take what is in flight.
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
