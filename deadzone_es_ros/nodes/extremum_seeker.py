"""``extremum_seeker`` node: the MOPP extremum seeker (core :class:`ExtremumSeeker`, §3.1).

On each θ(k): publishes /delta = δ(k+1) first (the controller waits for it), then
/delta_hat δ̂(k+1), /cost J(k), /gradient ξ(k) (eqs 3.3–3.15). Lockstep: δ(0) goes out on
the first /clock. Real time: δ(0) goes out once matched, and θ silent for
``stale_periods``·Ts of wall time freezes adaptation until θ returns. Services ``~/enable``
(SetBool) and ``~/reset`` (Trigger).
"""

from __future__ import annotations

import os
import signal
import sys

if os.path.basename(sys.argv[0]) == "extremum_seeker":
    # Until rclpy installs its handlers (run_node), a signal during the slow imports exits 0 quietly.
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))

import time

import numpy as np
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from ..config import build_seeker_config
from ..extremum_seeker import ExtremumSeeker
from ._common import (CLOCK_QOS, DATA_QOS, NanGuard, SequenceCheck, declare_node_parameters, main_for,
                      wait_until_matched)


class ExtremumSeekerNode(Node):
    NODE_NAME = "extremum_seeker"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.params = p = declare_node_parameters(self, "extremum_seeker")
        self.mode = p["mode"]
        self.seeker = ExtremumSeeker(build_seeker_config(p))
        self.stale_after_s = p["extremum_seeker.stale_periods"] * p["sample_time"]
        self.ready = False
        self.started = False           # δ(0) published
        self.stale = False
        self._refill = 0           # θ samples still to take (without adapting) after a stale gap
        self._last_theta_s = None
        self.last_cost = 0.0
        self.last_gradient = 0.0
        self.pub_delta = self.create_publisher(Float64, "/delta", DATA_QOS)
        self.pub_delta_hat = self.create_publisher(Float64, "/delta_hat", DATA_QOS)
        self.pub_cost = self.create_publisher(Float64, "/cost", DATA_QOS)
        self.pub_gradient = self.create_publisher(Float64, "/gradient", DATA_QOS)
        self.seq_theta = SequenceCheck(self, "/theta")
        self.guard_theta = NanGuard(self, "/theta", "skipping the sample and holding delta_hat")
        self.create_subscription(Float64, "/theta", self.on_theta, DATA_QOS)
        self._clock_sub = None
        if self.mode == "lockstep":
            self._clock_sub = self.create_subscription(Clock, "/clock", self.on_clock, CLOCK_QOS)
        self.create_service(SetBool, "~/enable", self.on_enable)
        self.create_service(Trigger, "~/reset", self.on_reset)

    def start(self):
        obs = self.params["observers"]
        wait_until_matched(self, [(self.pub_delta, 1 + obs), (self.pub_delta_hat, obs), (self.pub_cost, obs),
                                  (self.pub_gradient, obs)], self.params["match_timeout"])
        self.ready = True
        if self.mode == "realtime":
            self.publish_first_delta()
            steady = RclClock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(min(self.stale_after_s / 2, 0.5), self.check_stale, clock=steady)

    def finish(self):
        pass

    def publish_first_delta(self):
        if not self.started:
            self.started = True
            self.pub_delta.publish(Float64(data=float(self.seeker.delta[0])))

    def on_clock(self, msg: Clock):
        if self.ready and self._clock_sub is not None:
            self.publish_first_delta()
            self.destroy_subscription(self._clock_sub)    # only the first tick matters here
            self._clock_sub = None

    def check_stale(self):
        if self._last_theta_s is None or self.stale:
            return
        silent = time.monotonic() - self._last_theta_s
        if silent > self.stale_after_s:
            self.stale = True
            self.get_logger().warning(
                f"/theta silent for {silent:.3f} s (> stale_periods x sample_time = {self.stale_after_s:g} s): "
                f"adaptation frozen at delta_hat = {float(self.seeker.delta_hat[0]):.6g}")

    def on_theta(self, msg: Float64, info=None):
        self.seq_theta(info)
        if not self.ready:
            return
        self._last_theta_s = time.monotonic()
        if self.stale:
            # The cost window still holds samples from before the gap: adapt again only once
            # N fresh samples have replaced them, so J and ξ describe the plant as it is now.
            self.stale = False
            self._refill = self.seeker.config.cost_window
            self.get_logger().info(f"/theta is back: adaptation resumes after {self._refill} fresh samples")
        if self.guard_theta.accept(msg.data):
            adapt = self._refill == 0
            out = self.seeker.step(np.array([msg.data]), adapt=adapt)
            if not adapt:
                self._refill -= 1
                if self._refill == 0:
                    self.get_logger().info("adaptation resumed")
            delta, delta_hat = float(out.delta[0]), float(out.delta_hat[0])
            self.last_cost, self.last_gradient = float(out.cost[0]), float(out.gradient[0])
        else:
            delta = float(self.seeker.skip()[0])          # hold δ̂, keep the dither phase
            delta_hat = float(self.seeker.delta_hat[0])
        self.pub_delta.publish(Float64(data=delta))
        self.pub_delta_hat.publish(Float64(data=delta_hat))
        self.pub_cost.publish(Float64(data=self.last_cost))     # held J, ξ on a skipped sample
        self.pub_gradient.publish(Float64(data=self.last_gradient))

    def on_enable(self, request, response):
        self.seeker.set_enabled(request.data)
        response.success = True
        state = "enabled" if request.data else "disabled (delta_hat held, no dither)"
        response.message = f"adaptation {state}; delta_hat = {float(self.seeker.delta_hat[0]):.6g}"
        self.get_logger().info(response.message)
        return response

    def on_reset(self, request, response):
        self.seeker.reset()
        response.success = True
        response.message = f"reset: delta_hat = {float(self.seeker.delta_hat[0]):.6g}"
        self.get_logger().info(response.message)
        return response


def main(args=None):
    main_for(ExtremumSeekerNode, args)


if __name__ == "__main__":
    main()
