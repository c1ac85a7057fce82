"""``controller`` node: wires the controller runtime (:mod:`...core.controller_runtime`) to its topics.

LQG regulator + dead-zone inverse D̂_δ (core :class:`LqgController`). Lockstep: publishes
u(k) = D̂_δ(k)(−K x̂(k|k−1)) (eqs 2.2, 4.13) as soon as it holds δ(k) and has processed
measurement(k−1); measurement(k) advances x̂ to x̂(k+1|k). Real time: each measurement updates
x̂, then u is computed with the latest δ and published. Only the predictive estimator form fits
the graph (u(k) is produced before y(k) exists).

/measurement's positions are y in the design model's output order with u_applied last; its
header stamp is the plant's (system clock in real time), compared with this host's clock only
to decide whether a backlog may be queued behind it.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ...core.controller_runtime import CONTROLLER_PACINGS
from ...core.errors import ConfigError
from ...core.loop import build_controller
from ...core.topology import BY_NAME, readers
from ..guards import InputGate, NanGuard, SequenceCheck, within
from ..intra_process import IntraProcessBus, create_publisher, create_subscription
from ..lifecycle import lockstep_peers, main_for, start_answer_collector, wait_until_matched
from ..parameters import declare_node_parameters
from ..executor import take_queued
from ..qos import topic_qos

_MEASUREMENT, _DELTA, _U, _U_STAMPED, _EXCITATION = (BY_NAME[t] for t in ("/measurement", "/delta", "/u", "/u_stamped",
                                                                          "/excitation"))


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
        pacing = CONTROLLER_PACINGS[self.mode]
        self.collector = None                # real time, realtime.gc freeze: GC after answers
        if not pacing.lockstep:
            # before the plant can see u's publisher: locking this process's memory (mlockall)
            # took 60-90 ms, and measurements that came meanwhile were answered too late
            self.collector = start_answer_collector(self)
        self.runtime = pacing(config, build_controller(config), self._publish,
                              take_backlog=lambda: take_queued(self.gate_meas.subscription),
                              answered=self.collector.answered if self.collector is not None else lambda: None)
        self.controller = self.runtime.controller
        self.outputs = self.runtime.outputs
        # publications made, per topic, counted as each publish() returns (see the plant)
        self.published = {_U.name: 0, _EXCITATION.name: 0}
        self.pub_u = create_publisher(self, intra_process, Float64, _U, topic_qos(_U.name))
        # real time: u with the stamp of the measurement it answers, before /u (core.command_stamp)
        self.pub_u_stamped = (None if pacing.lockstep else
                              create_publisher(self, intra_process, JointState, _U_STAMPED, topic_qos(_U_STAMPED.name)))
        if self.pub_u_stamped is not None:
            self.published[_U_STAMPED.name] = 0
            self._u_stamped = JointState(name=["u"])
        # r¹(k) the controller added to u(k) (0 with excitation.kind: none), for identification.
        self.pub_excitation = create_publisher(self, intra_process, Float64, _EXCITATION,
                                               topic_qos(_EXCITATION.name))
        self.seq_meas = SequenceCheck(self, _MEASUREMENT.name)
        self.seq_delta = SequenceCheck(self, _DELTA.name)
        self.guard_meas = NanGuard(self, _MEASUREMENT.name, "skipping the filter update for this step",
                                   valid=within(config.parameters["controller.measurement_limit"]))
        self.guard_delta = NanGuard(self, _DELTA.name, "keeping the last valid delta")
        self.gate_meas = InputGate(self, _MEASUREMENT.name, pacing.lockstep, "the estimate is not updated")
        self.gate_delta = InputGate(self, _DELTA.name, pacing.lockstep, "the last valid delta is kept")
        self.gate_meas.subscription = create_subscription(
            self, intra_process, JointState, _MEASUREMENT, self.on_measurement, topic_qos(_MEASUREMENT.name))
        self.gate_delta.subscription = create_subscription(
            self, intra_process, Float64, _DELTA, self.on_delta, topic_qos(_DELTA.name))

    def start(self, executor):
        params = self.config.parameters
        pubs = [(self.pub_u, readers(_U, observers=params["observers"])),
                (self.pub_excitation, readers(_EXCITATION, observers=params["observers"]))]
        if self.pub_u_stamped is not None:     # the observers only: a plant of its own may read /u alone
            pubs.append((self.pub_u_stamped, readers(_U_STAMPED, nodes=(), observers=params["observers"])))
        wait_until_matched(self, executor, pubs, params["match_timeout"],
                           peers=(lockstep_peers(self, [(self.pub_u, _U.subscribers),
                                                        (self.pub_excitation, _EXCITATION.subscribers)])
                                  if self.runtime.lockstep else None))
        self.runtime.start()

    def finish(self):
        pass

    def report(self) -> dict:
        """What the controller refused: non-finite or implausible (beyond
        ``controller.measurement_limit``) samples, and messages of a second publisher; real time:
        the measurements of a backlog it took without answering them (after a stall of its own)."""
        return {"mode": self.mode, **self.runtime.report(), "rejected_measurement": self.guard_meas.rejected,
                "rejected_delta": self.guard_delta.rejected, "refused_measurement": self.gate_meas.refused,
                "refused_delta": self.gate_delta.refused, "published": dict(self.published),
                "gc_collections": None if self.collector is None else self.collector.collections,
                "gc_longest_us": None if self.collector is None else self.collector.point.longest_us}

    @property
    def k(self) -> int:
        return self.runtime.k

    def publish_u(self, delta: np.ndarray):
        self.runtime.publish_u(delta)

    def _publish(self, u: float, excitation: float) -> None:
        published = self.published
        if self.pub_u_stamped is not None:           # real time: the stamped u first, then the same u on /u
            stamped = self._u_stamped
            stamped.header.stamp.sec, stamped.header.stamp.nanosec = divmod(self.runtime.answers_ns, 1_000_000_000)
            stamped.effort = [u]
            self.pub_u_stamped.publish(stamped)
            published[_U_STAMPED.name] += 1
        self.pub_u.publish(Float64(data=u))          # first: the plant waits for it
        published[_U.name] += 1
        self.pub_excitation.publish(Float64(data=excitation))
        published[_EXCITATION.name] += 1

    def on_delta(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.gate_delta.admit(info, msg.data):
            return
        self.seq_delta(info)
        self.runtime.delta(msg.data if self.guard_delta.accept(msg.data) else None)

    def on_measurement(self, msg: JointState, info):       # two required arguments: rclpy passes MessageInfo
        if not self.gate_meas.admit(info, *msg.position):
            return
        self.seq_meas(info)
        values = list(msg.position)
        y = u_applied = None
        if len(values) != self.outputs + 1:
            self.get_logger().error(f"/measurement: expected {self.outputs + 1} positions, got {len(values)}")
        elif self.guard_meas.accept(*values):
            y, u_applied = np.array([values[:self.outputs]]), values[self.outputs]
        stamp = msg.header.stamp
        self.runtime.measurement(y, u_applied, stamp.sec * 1_000_000_000 + stamp.nanosec,
                                 info.get("received_timestamp") if info else None)


def main(args=None):
    main_for(ControllerNode, args)


if __name__ == "__main__":
    main()
