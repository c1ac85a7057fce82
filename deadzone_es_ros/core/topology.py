"""The graph's topology: every topic, its type, publisher, subscribers, QoS and series.

This one table is what the nodes, the orchestrator, the recorder, the monitor, replay, the
bag reader and the plots read. Adding a topic is one row here plus the line that publishes it.

Names are given as they resolve in the root namespace (``/theta``); nodes create their
endpoints with :attr:`Topic.relative` (``theta``), so ``-r __ns:=/robot1`` moves them to
``/robot1/theta``. ``/clock`` stays global, as ROS convention has it.

QoS is described here as plain data (the rosbag2 v9 field names); the ROS adapters turn it
into ``rclpy.qos.QoSProfile`` objects and the bag writer into ``offered_qos_profiles``.
"""

from __future__ import annotations

import re

from dataclasses import dataclass
from typing import Iterator

#: How the graph runs (parameter ``mode``).
MODES = ("lockstep", "realtime")
#: The nodes of the graph, in start order.
NODES = ("plant", "controller", "extremum_seeker")


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as data (rosbag2 v9 names)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 100


#: Every data topic: RELIABLE, KEEP_LAST, VOLATILE. The writer's history is deep (10 000
#: samples, ≈ 12 s of a lockstep run) because a reliable KEEP_LAST writer drops the oldest
#: unacknowledged sample when its history is full: with 100, a recorder or observer that fell
#: more than 100 steps behind on a loaded host lost messages. Depth is not part of QoS
#: matching, so any reader still matches.
DATA_QOS = QosSpec(depth=10_000)
#: /clock: RELIABLE too, so it also matches rclpy TimeSource's best-effort reader and lets the
#: recorder and observers keep every tick (a best-effort /clock lost some 0.05 % in transport).
CLOCK_QOS = DATA_QOS


@dataclass(frozen=True)
class Topic:
    """One row of the topology table."""

    name: str                          # resolved in the root namespace, e.g. "/theta"
    type: str                          # "pkg/msg/Type"
    publisher: str                     # node that publishes it
    subscribers: tuple[str, ...]       # graph nodes that subscribe to it
    description: str
    qos: QosSpec = DATA_QOS
    series: str | None = None          # Float64 topics: name of the per-step series (plots, summaries)
    label: str | None = None           # dashboard label
    plant_output: bool = False         # what the plant publishes (replay --plant-outputs-only)
    lockstep_only: bool = False
    realtime_only: bool = False        # carried in real time only (lockstep has no lateness to tell)
    per_step_extra: int = 0            # lockstep: messages beyond one per step (u(N), δ(N))
    run_series: bool = True            # one of the loop's signals that summaries, plots and series.csv show
    panel: bool = False                # a panel of its own in the run plots, below Fig 4.5's four (label)

    @property
    def relative(self) -> str:
        """The name a node creates its endpoint with: global for /clock, else namespace-relative."""
        return self.name if self.name == "/clock" else self.name.lstrip("/")


TOPICS: tuple[Topic, ...] = (
    # No graph node needs /clock to step (lockstep steps on sequence numbers): only the recorder
    # (which stamps messages in simulated time) and observers read it, so no node pays a Python
    # callback per tick for it. A node started with use_sim_time:=true still follows it.
    Topic("/clock", "rosgraph_msgs/msg/Clock", "plant", (),
          "simulated time t_k = k Ts, owned by the plant in lockstep", qos=CLOCK_QOS, plant_output=True,
          lockstep_only=True),
    Topic("/measurement", "sensor_msgs/msg/JointState", "plant", ("controller",),
          "y(k) and the applied input D_delta(u(k)), stamped t_k", plant_output=True),
    Topic("/theta", "std_msgs/msg/Float64", "plant", ("extremum_seeker",), "body angle theta(k) [rad]",
          series="theta", label="θ [rad]", plant_output=True),
    Topic("/u", "std_msgs/msg/Float64", "controller", ("plant",), "motor current command u(k) [A]",
          series="u", label="u [A]", per_step_extra=1),
    # Real time only: the same u(k) with the stamp of the /measurement it answers (effort[0] = u,
    # header.stamp copied from that measurement; 0 for u(0)), published just before /u, so the
    # plant can tell an answer to an older measurement from a fresh one (core/command_stamp.py).
    # /u stays as it was for today's users; lockstep (one step per u) needs no stamp.
    Topic("/u_stamped", "sensor_msgs/msg/JointState", "controller", ("plant",),
          "u(k) [A] in effort[0], stamped with the /measurement it answers (real time)", realtime_only=True),
    Topic("/excitation", "std_msgs/msg/Float64", "controller", (),
          "identification excitation r1(k) added to u(k) before the dead-zone inverse [A]", series="excitation",
          per_step_extra=1, run_series=False),
    Topic("/delta", "std_msgs/msg/Float64", "extremum_seeker", ("controller",),
          "compensator parameter delta(k+1) = delta_hat + dither", series="delta", per_step_extra=1),
    Topic("/delta_hat", "std_msgs/msg/Float64", "extremum_seeker", (), "estimate delta_hat(k+1)",
          series="delta_hat", label="δ̂"),
    Topic("/cost", "std_msgs/msg/Float64", "extremum_seeker", (), "cost J(k) = RMS of theta over N samples",
          series="cost", label="J"),
    Topic("/gradient", "std_msgs/msg/Float64", "extremum_seeker", (), "gradient estimate xi(k)",
          series="gradient", label="ξ"),
)

BY_NAME: dict[str, Topic] = {topic.name: topic for topic in TOPICS}
#: series name -> topic name, for every Float64 series topic.
SERIES_TOPICS: dict[str, str] = {t.series: t.name for t in TOPICS if t.series}
#: The loop's signals a run is summarised and plotted from, in series.csv's column order.
RUN_SERIES = tuple(t.series for t in TOPICS if t.series and t.run_series)
#: What the plant publishes: ``replay --plant-outputs-only`` plays these.
PLANT_OUTPUT_TOPICS = tuple(t.name for t in TOPICS if t.plant_output)


def normalize_namespace(namespace: str) -> str:
    """``robot1``, ``/robot1/`` -> ``/robot1``; empty or ``/`` -> ``/`` (the root namespace).
    A token that is no ROS name (letters, digits and ``_``, not starting with a digit) is a
    ValueError naming it."""
    if not isinstance(namespace, str) and namespace is not None:
        raise ValueError(f"namespace {namespace!r} is not a string")
    parts = [p for p in (namespace or "").split("/") if p]
    for part in parts:
        if not is_name_token(part):
            raise ValueError(f"namespace '{namespace}': '{part}' is not a valid ROS name "
                             "(letters, digits and _, not starting with a digit)")
    return "/" + "/".join(parts)


_NAME_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def is_name_token(token: str) -> bool:
    """Whether ``token`` is one part of a ROS name: letters, digits and ``_``, not starting with a digit."""
    return bool(_NAME_TOKEN.fullmatch(token))


def resolve(name: str, namespace: str = "/") -> str:
    """The full name of a table topic in ``namespace``: ``/robot1/theta``; ``/clock`` stays global."""
    topic = BY_NAME.get(name)
    relative = topic.relative if topic is not None else name.lstrip("/")
    if relative.startswith("/"):
        return relative
    ns = normalize_namespace(namespace)
    return f"{ns.rstrip('/')}/{relative}"


def topics_for(mode: str) -> tuple[Topic, ...]:
    """The topics a graph in ``mode`` carries."""
    return tuple(t for t in TOPICS if not (t.lockstep_only if mode != "lockstep" else t.realtime_only))


def published_by(node: str) -> tuple[Topic, ...]:
    return tuple(t for t in TOPICS if t.publisher == node)


def subscribed_by(node: str) -> tuple[Topic, ...]:
    return tuple(t for t in TOPICS if node in t.subscribers)


def readers(topic: Topic, nodes: tuple[str, ...] = NODES, observers: int = 0) -> int:
    """How many subscriptions a publisher of ``topic`` waits for: its graph subscribers among
    ``nodes`` plus ``observers`` (recorder, monitor)."""
    return sum(1 for node in topic.subscribers if node in nodes) + observers


def iter_edges(mode: str, nodes: tuple[str, ...] = NODES) -> Iterator[tuple[Topic, str, tuple[str, ...]]]:
    """(topic, publisher or '', subscribers) restricted to the running ``nodes``."""
    for topic in topics_for(mode):
        yield (topic, topic.publisher if topic.publisher in nodes else "",
               tuple(s for s in topic.subscribers if s in nodes))


__all__ = ["normalize_namespace", "resolve", "MODES", "NODES", "QosSpec", "DATA_QOS", "CLOCK_QOS", "Topic", "TOPICS", "BY_NAME",
           "SERIES_TOPICS", "RUN_SERIES", "PLANT_OUTPUT_TOPICS", "topics_for", "published_by",
           "subscribed_by", "readers", "iter_edges"]
