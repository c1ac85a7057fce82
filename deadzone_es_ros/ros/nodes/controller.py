"""``controller`` node: LQG regulator + dead-zone inverse D̂_δ (core :class:`LqgController`).

Lockstep: publishes u(k) = D̂_δ(k)(−K x̂(k|k−1)) (eqs 2.2, 4.13) as soon as it holds δ(k)
and has processed measurement(k−1); measurement(k) advances x̂ to x̂(k+1|k). Real time:
each measurement updates x̂, then u is computed with the latest δ and published. Only the
predictive estimator form fits the graph (u(k) is produced before y(k) exists).
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ...core.errors import ConfigError
from ...core.loop import build_controller
from ...core.summary import Histogram
from ...core.topology import BY_NAME, readers
from ..guards import InputGate, NanGuard, SequenceCheck, within
from ..intra_process import IntraProcessBus, create_publisher, create_subscription
from ..lifecycle import lockstep_peers, main_for, start_answer_collector, wait_until_matched
from ..parameters import declare_node_parameters
from ..executor import take_queued
from ..qos import topic_qos
from ..realtime import AnswerCollector

_MEASUREMENT, _DELTA, _U, _EXCITATION = (BY_NAME[t] for t in ("/measurement", "/delta", "/u", "/excitation"))


class ControllerNode(Node):
    NODE_NAME = "controller"

    def __init__(self, intra_process: IntraProcessBus | None = None):
        super().__init__(self.NODE_NAME)
        self.config = config = declare_node_parameters(self, "controller")
        if config.controller.estimator_form != "predictive":
            raise ConfigError(
                "parameter 'controller.estimator_form': 'current' is not supported by the node graph "
                "(u(k) is published before y(k) exists); use 'predictive'")
        self.mode = config.mode
        if intra_process is not None:        # composed (graph_container --use-intra-process-comms)
            intra_process.join(self, self.mode)
        self.controller = build_controller(config)
        self.outputs = self.controller.design.C.shape[0]
        self.ready = False
        self.k = 0                       # index of the next u to publish
        # publications made, per topic, counted as each publish() returns (see the plant)
        self.published = {_U.name: 0, _EXCITATION.name: 0}
        self.measured = 0                # measurements processed (lockstep: must be == k before u(k))
        self.deltas: deque[np.ndarray] = deque()   # lockstep: δ(k), δ(k+1), … not used yet
        # last valid δ; real time starts without compensation (δ = 0) until the seeker speaks, so the
        # controller answers the plant's first measurement whoever else is up
        self.delta_latest = np.zeros(1) if self.mode == "realtime" else None
        self.u_last = np.zeros(1)        # the u command fed to the filter's update
        # real time: a measurement older than half a period when it is handled (stamped by the
        # plant at its deadline) may have a backlog behind it (this process was stalled): the
        # queued ones are taken first, each updating the estimate, and only the newest is answered.
        # The stamp only decides whether to look (a clock offset between hosts, or a replay's old
        # stamps, makes it look more or less often); what is answered is the newest held.
        self._stale_after_ns = int(round(config.sample_time * 1e9)) // 2
        self._catching_up = False
        self.backlog_skipped = 0         # measurements taken in a catch-up and not answered
        # real time: measurement received (its reader's stamp) → u published, 1 µs bins to 100 ms
        self.answer_us = Histogram(width=1.0, bins=100_000)
        self.collector: AnswerCollector | None = None     # real time, realtime.gc freeze: GC after answers
        if self.mode == "realtime":
            # before the plant can see u's publisher: locking this process's memory (mlockall)
            # took 60-90 ms, and measurements that came meanwhile were answered too late
            self.collector = start_answer_collector(self)
        self.pub_u = create_publisher(self, intra_process, Float64, _U, topic_qos(_U.name))
        # r¹(k) the controller added to u(k) (0 with excitation.kind: none), for identification.
        self.pub_excitation = create_publisher(self, intra_process, Float64, _EXCITATION,
                                               topic_qos(_EXCITATION.name))
        self.seq_meas = SequenceCheck(self, _MEASUREMENT.name)
        self.seq_delta = SequenceCheck(self, _DELTA.name)
        self.guard_meas = NanGuard(self, _MEASUREMENT.name, "skipping the filter update for this step",
                                   valid=within(config.parameters["controller.measurement_limit"]))
        self.guard_delta = NanGuard(self, _DELTA.name, "keeping the last valid delta")
        lockstep = self.mode == "lockstep"
        self.gate_meas = InputGate(self, _MEASUREMENT.name, lockstep, "the estimate is not updated")
        self.gate_delta = InputGate(self, _DELTA.name, lockstep, "the last valid delta is kept")
        self.gate_meas.subscription = create_subscription(
            self, intra_process, JointState, _MEASUREMENT, self.on_measurement, topic_qos(_MEASUREMENT.name))
        self.gate_delta.subscription = create_subscription(
            self, intra_process, Float64, _DELTA, self.on_delta, topic_qos(_DELTA.name))

    def start(self, executor):
        params = self.config.parameters
        wait_until_matched(self, executor, [(self.pub_u, readers(_U, observers=params["observers"])),
                                            (self.pub_excitation,
                                             readers(_EXCITATION, observers=params["observers"]))],
                           params["match_timeout"],
                           peers=(lockstep_peers(self, [(self.pub_u, _U.subscribers),
                                                        (self.pub_excitation, _EXCITATION.subscribers)])
                                  if self.mode == "lockstep" else None))
        self.ready = True
        self.try_publish()

    def finish(self):
        pass

    def report(self) -> dict:
        """What the controller refused: non-finite or implausible (beyond
        ``controller.measurement_limit``) samples, and messages of a second publisher; real time:
        the measurements of a backlog it took without answering them (after a stall of its own)."""
        return {"mode": self.mode, "published_u": self.k, "rejected_measurement": self.guard_meas.rejected,
                "rejected_delta": self.guard_delta.rejected, "refused_measurement": self.gate_meas.refused,
                "refused_delta": self.gate_delta.refused, "published": dict(self.published),
                "answer_us": self.answer_us.distribution(), "backlog_skipped": self.backlog_skipped,
                "gc_collections": None if self.collector is None else self.collector.collections,
                "gc_longest_us": None if self.collector is None else self.collector.point.longest_us}

    def publish_u(self, delta: np.ndarray):
        u = self.controller.command(delta)
        self.u_last = u
        self.k += 1
        published = self.published
        self.pub_u.publish(Float64(data=float(u[0])))          # first: the plant waits for it
        published[_U.name] += 1
        self.pub_excitation.publish(Float64(data=float(self.controller.last_excitation)))
        published[_EXCITATION.name] += 1

    def try_publish(self):
        """u(k) once δ(k) is here and measurement(k−1) is processed (real time: only u(0),
        which starts the plant's clock; later u answer measurements)."""
        if self.mode != "lockstep":
            if self.ready and self.k == 0 and self.delta_latest is not None:
                self.publish_u(self.delta_latest)
            return
        while self.ready and self.deltas and self.measured == self.k:
            self.publish_u(self.deltas.popleft())

    def on_delta(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.gate_delta.admit(info, msg.data):
            return
        self.seq_delta(info)
        if self.guard_delta.accept(msg.data):
            self.delta_latest = np.array([msg.data])
        if self.mode != "lockstep":
            self.try_publish()
            return
        if self.delta_latest is None:
            self.delta_latest = np.zeros(1)
        self.deltas.append(self.delta_latest.copy())
        self.try_publish()

    def on_measurement(self, msg: JointState, info):       # two required arguments: rclpy passes MessageInfo
        if not self.gate_meas.admit(info, *msg.position):
            return
        self.seq_meas(info)
        values = list(msg.position)
        if len(values) != self.outputs + 1:
            self.get_logger().error(f"/measurement: expected {self.outputs + 1} positions, got {len(values)}")
        elif self.guard_meas.accept(*values):
            y = np.array([values[:self.outputs]])
            self.controller.update(y, self.u_last, np.array([values[self.outputs]]))
        if self.mode == "lockstep":
            self.measured += 1
            self.try_publish()
        else:                    # real time: answer the newest measurement, whoever else is up
            if self._catching_up:
                self.backlog_skipped += 1
                return
            stamp = msg.header.stamp
            if time.time_ns() - (stamp.sec * 1_000_000_000 + stamp.nanosec) > self._stale_after_ns:
                self._catching_up = True
                try:             # the measurements queued behind this one update the estimate, in order
                    take_queued(self.gate_meas.subscription)
                finally:
                    self._catching_up = False
            self.publish_u(self.delta_latest)
            received = info.get("received_timestamp") if info else None
            if received:         # the controller's share of the control latency (system clock)
                answer = (time.time_ns() - received) / 1e3
                self.answer_us.add(answer)
            if self.collector is not None:
                self.collector.answered()     # u is out; the next measurement is a period away


def main(args=None):
    main_for(ControllerNode, args)


if __name__ == "__main__":
    main()
