"""Intra-process communication between the nodes of one ``graph_container``, as rclcpp's
intra-process manager does it (``graph_container --use-intra-process-comms``).

A message a composed node publishes reaches the composed nodes that subscribe to it as the
Python object itself: no deserialisation, no wait-set wake-up and no callback dispatch through
DDS per hop. It is also written to DDS, every time, so that a subscriber outside (the
orchestrator's observer, ``ros2 topic echo``, a recorder process) sees the same publications
and the same sequence numbers as from the process graph: an observer that joined late counts
the steps it missed by them. (rclcpp skips that write while no outside subscriber is matched;
here the sequence numbers are part of the graph's interface.)

* **Deliveries are queued and run by the executor** (one guard condition), never inside
  ``publish()``: a lockstep step is a loop (θ → seeker → δ → controller → u → plant → θ …), and
  a subscriber run inside its publisher's ``publish()`` would nest the next step in the current
  one. At most :data:`BATCH` deliveries per wake-up, so timers, services and DDS inputs still
  get their turn.
* **The ROS graph still shows every subscriber.** Each in-process subscriber also has a DDS
  subscription (best effort, depth 1), so ``ros2 topic info``, the publishers' matching and
  the lockstep peer check see it as before. That reader is never read (DDS's delivery to it
  costs the publisher a few microseconds): what reaches a composed node on an in-process topic
  comes from its in-process publisher only, so a stray publisher outside the container cannot
  reach it (in lockstep its messages would be refused anyway).
* **Messages are shared, not copied**: a publisher hands over a message it does not touch
  again (every node here builds a new one per publication), and subscribers only read theirs.
* **Lockstep only.** In real time the plant publishes from its own loop thread at its deadlines;
  a delivery would then run a subscriber on the wrong thread, so the container refuses the option.

Each delivery carries a MessageInfo like rclpy's (``publication_sequence_number`` counting from 1
per publisher, reception and source stamps = the publication's wall time), which the nodes'
input gates and sequence checks read as they read DDS's.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any, Callable

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..core.errors import ConfigError
from ..core.topology import Topic
from .environment import INTRA_PROCESS_FLAG

#: Deliveries run per executor wake-up at most (16 lockstep steps of 4 in-process hops), after
#: which the executor waits once (timeout 0 when more are queued) for its other entities.
BATCH = 64

#: The option, as a ``graph_container`` command-line flag (before ``--ros-args``).
FLAG = INTRA_PROCESS_FLAG


class IntraProcessPublisher:
    """A composed node's publisher: in-process subscribers get the message object (queued on the
    bus), a composed recorder writes it at once, and DDS gets it too (see the module docstring).
    Answers what the nodes ask of an rclpy publisher (``topic_name``, ``get_subscription_count``,
    ``wait_for_all_acked``)."""

    def __init__(self, bus: "IntraProcessBus", dds_publisher):
        self._bus = bus
        self._dds = dds_publisher
        self.topic_name = dds_publisher.topic_name
        self.sequence = 0

    def publish(self, msg) -> None:
        # DDS first: a publish that raises (a stop shut the context down) reaches no one, not the
        # bag or a composed node either, and the publisher's count stays what went out
        self._dds.publish(msg)       # DDS's sequence number stays this one's (see the module docstring)
        self.sequence += 1
        bus = self._bus
        local = bus.subscribers(self.topic_name)
        taps = bus.taps(self.topic_name)
        if local or taps:
            now = time.time_ns()
            info = {"publication_sequence_number": self.sequence, "reception_sequence_number": self.sequence,
                    "source_timestamp": now, "received_timestamp": now}
            for tap in taps:                  # a composed recorder: written now, in publication order
                tap(msg, info)
            if local:
                bus.enqueue(local, msg, info)

    def get_subscription_count(self) -> int:
        return self._dds.get_subscription_count()

    def wait_for_all_acked(self, timeout=None) -> bool:
        return self._dds.wait_for_all_acked(timeout) if timeout is not None else self._dds.wait_for_all_acked()


class IntraProcessBus:
    """The container's in-process topics: which composed nodes publish and subscribe to them
    (the topology table's publisher and subscribers among ``composed``), and the queue of
    deliveries the executor runs (see the module docstring)."""

    def __init__(self, composed: tuple[str, ...]):
        self.composed = frozenset(composed)
        self._subscribers: dict[str, list[Callable]] = {}     # full topic name -> callbacks
        self._taps: dict[str, list[Callable]] = {}            # full topic name -> recorders' callbacks
        self._queue: deque = deque()
        self._guard = None
        self._woken = False
        #: deliveries run, and executor wake-ups that ran them (the benchmark's figures)
        self.delivered = 0
        self.wakeups = 0

    def in_process(self, topic: Topic) -> bool:
        """Whether ``topic`` is published by a composed node for a composed subscriber."""
        return topic.publisher in self.composed and any(s in self.composed for s in topic.subscribers)

    def join(self, node, mode: str) -> None:
        """A composed node joins (before it creates its endpoints); the first one owns the guard
        condition that wakes the executor for queued deliveries."""
        if mode != "lockstep":
            raise ConfigError(f"{FLAG} needs mode lockstep: in real time the plant publishes from its own "
                              "loop thread, where an in-process delivery would run another node's callback")
        if self._guard is None:
            self._guard = node.create_guard_condition(self.dispatch)

    def subscribers(self, topic_name: str) -> list[Callable]:
        return self._subscribers.get(topic_name, [])

    def taps(self, topic_name: str) -> list[Callable]:
        return self._taps.get(topic_name, [])

    def enqueue(self, callbacks: list[Callable], msg, info: dict) -> None:
        for callback in callbacks:
            self._queue.append((callback, msg, info))
        if not self._woken:
            self._woken = True
            self._guard.trigger()

    def dispatch(self) -> None:
        """Executor thread (the guard condition's callback): run the queued deliveries, oldest
        first, including those they queue, up to :data:`BATCH`; wake again for the rest."""
        self._woken = False
        self.wakeups += 1
        queue = self._queue
        for _ in range(BATCH):
            if not queue:
                return
            callback, msg, info = queue.popleft()
            self.delivered += 1
            callback(msg, info)
        if queue and not self._woken:
            self._woken = True
            self._guard.trigger()

    # -- endpoints -----------------------------------------------------------------------------
    def create_publisher(self, node, msg_type, topic: Topic, qos: QoSProfile):
        dds = node.create_publisher(msg_type, topic.relative, qos)
        # every composed publisher: a composed recorder may tap any topic
        return IntraProcessPublisher(self, dds) if topic.publisher in self.composed else dds

    def create_subscription(self, node, msg_type, topic: Topic, callback: Callable[[Any, dict], None],
                            qos: QoSProfile):
        if not self.in_process(topic):
            return node.create_subscription(msg_type, topic.relative, callback, qos)
        dds = self._presence(node, msg_type, topic, qos)
        self._subscribers.setdefault(dds.topic_name, []).append(callback)
        return dds

    def create_recording(self, node, msg_type, topic: Topic, callback: Callable[[Any, dict], None],
                         qos: QoSProfile):
        """A composed recorder's subscription: ``callback(msg, info)`` runs inside each
        ``publish()`` of a composed publisher (a recorder publishes nothing, so nothing nests),
        which keeps the bag in publication order and leaves nothing in flight at a stop; a topic
        no composed node publishes is an ordinary DDS subscription, None here (the caller makes it)."""
        if topic.publisher not in self.composed:
            return None
        dds = self._presence(node, msg_type, topic, qos)
        self._taps.setdefault(dds.topic_name, []).append(callback)
        return dds

    def _presence(self, node, msg_type, topic: Topic, qos: QoSProfile):
        """The DDS subscription that shows an in-process subscriber in the ROS graph (never read)."""
        presence = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=qos.durability)
        dds = node.create_subscription(msg_type, topic.relative, lambda msg: None, presence)
        dds.taken_by_owner = True                 # LeanExecutor: not waited on, never read
        return dds


def create_publisher(node, bus: IntraProcessBus | None, msg_type, topic: Topic, qos: QoSProfile):
    """A node's publisher of graph topic ``topic``: in-process when composed with ``bus``."""
    if bus is None:
        return node.create_publisher(msg_type, topic.relative, qos)
    return bus.create_publisher(node, msg_type, topic, qos)


def create_subscription(node, bus: IntraProcessBus | None, msg_type, topic: Topic, callback, qos: QoSProfile):
    """A node's subscription to graph topic ``topic`` (``callback(msg, info)``): in-process when
    composed with ``bus`` and a composed node publishes it."""
    if bus is None:
        return node.create_subscription(msg_type, topic.relative, callback, qos)
    return bus.create_subscription(node, msg_type, topic, callback, qos)
