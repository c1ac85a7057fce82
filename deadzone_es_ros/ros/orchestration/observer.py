"""The orchestrator's in-process observer: a thin rclpy node that counts every graph topic
and keeps the Float64 series, in its own context and domain (see :class:`Observer`)."""

from __future__ import annotations

import atexit
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from ...core.summary import span_rate
from ...core.topology import resolve, topics_for
from ...io.cdr import cdr_float64, clock_stamp_ns
from ..guards import SequenceTracker


@dataclass
class Observation:
    """What the observer received: per-topic counts and receive times, Float64 series."""

    counts: dict[str, int]
    receive_times: dict[str, np.ndarray]         # monotonic seconds per message
    values: dict[str, np.ndarray]                # series name -> values in arrival order
    measurement_stamps_ns: np.ndarray            # header.stamp [ns] of each /measurement
    answer_stamps_ns: np.ndarray                 # header.stamp [ns] of each /u_stamped (real time)
    sequence_gaps: dict[str, int]
    last_clock_s: float | None
    sim_receipts: dict[str, tuple[int, float, float]] = field(default_factory=dict)
    # topic -> (messages received once /clock ran, sim time of the first, of the last) [lockstep]

    def wall_time_s(self, topic: str = "/theta") -> float | None:
        """Wall-clock span from the first to the last ``topic`` sample received (the run's
        ``wall_time_s``; the recorder stores the same span of /theta in the bag)."""
        times = self.receive_times.get(topic)
        if times is None or len(times) < 2:
            return None
        return float(times[-1] - times[0])

    def series(self, name: str) -> np.ndarray:
        return self.values[name]

    def rate_hz(self, topic: str, sim_time: bool = False,
                window: tuple[float, float] | None = None) -> float | None:
        """Messages per second over the receive span: in simulated time (``sim_time``: the
        observer's /clock at each receipt, lockstep) or wall time (only the messages received
        inside ``window`` = (t0, t1) monotonic seconds, if given)."""
        if sim_time:
            return span_rate(*self.sim_receipts.get(topic, (0, 0.0, 0.0)))
        times = self.receive_times.get(topic)
        if times is not None and window is not None:
            times = times[(times >= window[0]) & (times <= window[1])]
        if times is None or len(times) < 2:
            return None
        return span_rate(len(times), times[0], times[-1])


class Observer:
    """In-process rclpy node subscribed to every graph topic (its own context and domain).

    Subscriptions take the serialized bytes (``raw=True``) and the callbacks only unpack the
    one double / stamp they keep and append to lists: the observer shares the 2 cores with
    the graph it measures, so it must cost as little per message as possible.
    """

    def __init__(self, domain_id: int, mode: str, qos_depth: int = 100000, namespace: str = "/",
                 topics: Iterable[str] | None = None):
        # This process joins DDS too: loopback discovery before rclpy is first imported.
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        import rclpy

        from ..executor import LeanExecutor
        from ..message_types import message_class
        from ..qos import topic_qos

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=_no_signals())
        self.node = rclpy.create_node("graph_observer", context=self.context,
                                      start_parameter_services=False)
        # Only the topics asked for (table names; default all): every reader costs each of its
        # publishers one more delivery per message, so a progress display watches three topics
        # and leaves the rest to the recorder.
        wanted = None if topics is None else set(topics)
        #: table name -> the name it has in this graph's namespace (the observer's keys stay table
        #: names), for every topic of the graph (watched or not: matching checks them all)
        self.resolved = {topic.name: resolve(topic.name, namespace) for topic in topics_for(mode)}
        topics = tuple(t for t in topics_for(mode) if wanted is None or t.name in wanted)
        self.topics = tuple(t.name for t in topics)
        self.namespace = namespace
        self.lock = threading.Lock()
        self.counts = {topic.name: 0 for topic in topics}
        self.times: dict[str, list[float]] = {topic.name: [] for topic in topics}
        self.values: dict[str, list[float]] = {topic.series: [] for topic in topics if topic.series}
        self.stamps: list[int] = []
        self.answer_stamps: list[int] = []           # /u_stamped (real time): the measurement each u answers
        self.sequences = {topic.name: SequenceTracker() for topic in topics}
        self.last_clock_s = None
        self.sim_receipts: dict[str, list] = {}      # topic -> [n, first sim s, last sim s]
        self.subscriptions = {}
        for topic in topics:
            if topic.name == "/clock":
                callback = self._on_clock
            elif topic.series:
                callback = self._callback(topic.name, self.values[topic.series], cdr_float64)
            else:                                    # /measurement, /u_stamped: keep the header stamp
                callback = self._callback(topic.name, self.answer_stamps if topic.name == "/u_stamped" else
                                          self.stamps, clock_stamp_ns)
            # Deep reader history: a busy test process never drops a sample of a fast lockstep run.
            self.subscriptions[topic.name] = self.node.create_subscription(
                message_class(topic.type), self.resolved[topic.name], callback, topic_qos(topic.name, depth=qos_depth),
                raw=True)
        self.executor = LeanExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="graph-observer", daemon=True)
        self._thread.start()
        self._closed = False
        # Closed before the interpreter finalizes, however the process ends: a daemon thread that
        # comes back from rclpy's wait during finalization is ended by pthread_exit, whose forced
        # unwinding through rclpy's C++ frames aborts the process (SIGABRT, seen in a CI run).
        atexit.register(self.close)

    def _spin(self):
        try:
            self.executor.spin()
        except Exception as exc:  # noqa: BLE001 - context shut down by close(), else reported
            if self.context.ok():
                print(f"graph observer: spin failed: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                import traceback
                traceback.print_exc()

    def _receipt(self, topic: str, info) -> None:
        """Count one message (lock held): receive time, sequence, simulated time of receipt."""
        self.counts[topic] += 1
        self.times[topic].append(time.monotonic())
        self.sequences[topic].register(info.get("publication_sequence_number") if info else None)
        clock = self.last_clock_s
        if clock is not None:
            entry = self.sim_receipts.get(topic)
            if entry is None:
                self.sim_receipts[topic] = [1, clock, clock]
            else:
                entry[0] += 1
                entry[2] = clock

    def _callback(self, topic: str, kept: list, decode: Callable[[bytes], Any]):
        """Count one message of ``topic`` and append ``decode(bytes)`` to ``kept``."""
        lock, append, receipt = self.lock, kept.append, self._receipt

        def callback(data, info):
            with lock:
                append(decode(data))
                receipt(topic, info)
        return callback

    def _on_clock(self, data, info):
        with self.lock:
            self.last_clock_s = clock_stamp_ns(data) * 1e-9
            self._receipt("/clock", info)

    def count(self, topic: str) -> int:
        return self.counts[topic]

    def published(self, topic: str) -> int:
        """How many messages ``topic``'s publisher has sent, as far as known here: its last
        publication sequence number (1 for the first sample), so samples this observer missed
        while it was still being discovered count too; never less than the messages received."""
        return max(self.counts[topic], self.sequences[topic].last or 0)

    def drain(self, quiet_s: float = 0.25, timeout_s: float = 5.0) -> None:
        """Wait until no message arrived for ``quiet_s`` (at most ``timeout_s``): the samples
        already in the readers' queues are counted before a snapshot."""
        deadline = time.monotonic() + timeout_s
        last, quiet_since = None, time.monotonic()
        while time.monotonic() < deadline:
            total = sum(self.counts.values())
            if total != last:
                last, quiet_since = total, time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return
            time.sleep(0.02)

    def latest(self, name: str) -> float | None:
        values = self.values.get(name)
        return values[-1] if values else None

    def missing_matches(self, expected: Mapping[str, tuple[str, tuple[str, ...]]]) -> list[str]:
        """Graph edges not yet discovered (publisher or subscriber node missing, observer unmatched)."""
        missing = []
        ns = self.namespace
        for topic, (publisher, subscribers) in expected.items():
            full = self.resolved.get(topic, topic)
            pubs = {info.node_name for info in self.node.get_publishers_info_by_topic(full)
                    if info.node_namespace == ns}
            subs = {info.node_name for info in self.node.get_subscriptions_info_by_topic(full)
                    if info.node_namespace == ns}
            if publisher and publisher not in pubs:
                missing.append(f"{topic}: publisher {publisher}")
            for sub in subscribers:
                if sub not in subs:
                    missing.append(f"{topic}: subscriber {sub}")
            if publisher and topic in self.subscriptions and self.subscriptions[topic].get_publisher_count() < 1:
                missing.append(f"{topic}: observer not matched")
        return missing

    def snapshot(self) -> Observation:
        with self.lock:
            return Observation(
                counts=dict(self.counts),
                receive_times={t: np.asarray(v, dtype=float) for t, v in self.times.items()},
                values={n: np.asarray(v, dtype=float) for n, v in self.values.items()},
                measurement_stamps_ns=np.asarray(self.stamps, dtype=np.int64),
                answer_stamps_ns=np.asarray(self.answer_stamps, dtype=np.int64),
                sequence_gaps={t: q.gaps for t, q in self.sequences.items()}, last_clock_s=self.last_clock_s,
                sim_receipts={t: tuple(v) for t, v in self.sim_receipts.items()})

    def close(self):
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        self._thread.join(timeout=2.0)     # the spin thread is out of its wait before entities go
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _no_signals():
    from rclpy.signals import SignalHandlerOptions
    return SignalHandlerOptions.NO


