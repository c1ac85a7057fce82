"""``controller`` node: LQG regulator + dead-zone inverse D̂_δ (core :class:`LqgController`).

Lockstep: publishes u(k) = D̂_δ(k)(−K x̂(k|k−1)) (eqs 2.2, 4.13) as soon as it holds δ(k)
and has processed measurement(k−1); measurement(k) advances x̂ to x̂(k+1|k). Real time:
each measurement updates x̂, then u is computed with the latest δ and published. Only the
predictive estimator form fits the graph (u(k) is produced before y(k) exists).
"""

from __future__ import annotations

import os
import signal
import sys

if os.path.basename(sys.argv[0]) == "controller":
    # Until rclpy installs its handlers (run_node), a signal during the slow imports exits 0 quietly.
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))

from collections import deque

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..config import ConfigError
from ..lqg import LqgController, design_lqg
from ..models import build_model
from ._common import DATA_QOS, NanGuard, SequenceCheck, declare_node_parameters, main_for, wait_until_matched


class ControllerNode(Node):
    NODE_NAME = "controller"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.params = p = declare_node_parameters(self, "controller")
        if p["controller.estimator_form"] != "predictive":
            raise ConfigError(
                "parameter 'controller.estimator_form': 'current' is not supported by the node graph "
                "(u(k) is published before y(k) exists); use 'predictive'")
        self.mode = p["mode"]
        model = build_model(p)
        self.outputs = len(model.output_names)
        design = design_lqg(model, p["controller.state_weight"], p["controller.input_weight"],
                            p["controller.process_noise_cov"], p["controller.measurement_noise_cov"])
        self.controller = LqgController(design, p["controller.estimator_form"], p["controller.kalman_input"])
        self.ready = False
        self.k = 0                       # index of the next u to publish
        self.measured = 0                # measurements processed (lockstep: must be == k before u(k))
        self.deltas: deque[np.ndarray] = deque()   # lockstep: δ(k), δ(k+1), … not used yet
        self.delta_latest = None         # real time / NaN fallback: last valid δ
        self.u_last = np.zeros(1)        # the u command fed to the filter's update
        self.pub_u = self.create_publisher(Float64, "/u", DATA_QOS)
        self.seq_meas = SequenceCheck(self, "/measurement")
        self.seq_delta = SequenceCheck(self, "/delta")
        self.guard_meas = NanGuard(self, "/measurement", "skipping the filter update for this step")
        self.guard_delta = NanGuard(self, "/delta", "keeping the last valid delta")
        self.create_subscription(JointState, "/measurement", self.on_measurement, DATA_QOS)
        self.create_subscription(Float64, "/delta", self.on_delta, DATA_QOS)

    def start(self):
        wait_until_matched(self, [(self.pub_u, 1 + self.params["observers"])], self.params["match_timeout"])
        self.ready = True
        self.try_publish()

    def finish(self):
        pass

    def publish_u(self, delta: np.ndarray):
        u = self.controller.command(delta)
        self.u_last = u
        self.k += 1
        self.pub_u.publish(Float64(data=float(u[0])))

    def try_publish(self):
        """u(k) once δ(k) is here and measurement(k−1) is processed (real time: only u(0),
        which starts the plant's clock; later u answer measurements)."""
        if self.mode != "lockstep":
            if self.ready and self.k == 0 and self.delta_latest is not None:
                self.publish_u(self.delta_latest)
            return
        while self.ready and self.deltas and self.measured == self.k:
            self.publish_u(self.deltas.popleft())

    def on_delta(self, msg: Float64, info=None):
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

    def on_measurement(self, msg: JointState, info=None):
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
        elif self.ready and self.delta_latest is not None:
            self.publish_u(self.delta_latest)


def main(args=None):
    main_for(ControllerNode, args)


if __name__ == "__main__":
    main()
