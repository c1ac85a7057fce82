"""``plant`` node: the WHEEL model behind the true dead-zone (core :class:`WheelPlant`).

Lockstep: one step per /u message (the next of the controller's publications): y(k), θ(k),
then /clock(t_{k+1}) (the plant owns sim time, t_k = k·round(Ts·1e9) ns).

Real time, as a robot driver: once its readers are discovered the plant steps on its own timer,
whatever the others do, applying the latest valid u (a step without a new u counts as a late
control). A watchdog applies u = 0 (motor off) while no valid u has arrived for
``command_timeout`` and says so once; after a stall (the process paused, a tick late by more
than a period) it does not replay the missed steps with a stale u: it skips to the current
time and counts them (``missed_steps`` in its report). u is saturated at ``actuator_limit``.

Stops after ``simulation.t_end`` and idles; exits with status 3 when |θ| exceeds ``tilt_limit``.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ...core.loop import build_plant
from ...core.summary import Histogram
from ...core.topology import BY_NAME, readers
from ..guards import InputGate, NanGuard, SequenceCheck
from ..lifecycle import NodeExit, main_for, wait_until_matched
from ..parameters import declare_node_parameters
from ..qos import topic_qos

TILT_EXIT_STATUS = 3
_MEASUREMENT, _THETA, _CLOCK, _U = (BY_NAME[t] for t in ("/measurement", "/theta", "/clock", "/u"))


class PlantNode(Node):
    NODE_NAME = "plant"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.config = config = declare_node_parameters(self, "plant")
        self.mode = config.mode
        self.plant = build_plant(config)
        self.sample_time = config.sample_time
        self.step_ns = int(round(self.sample_time * 1e9))
        self.steps = config.steps
        self.tilt_limit = config.plant.tilt_limit
        self.observers = config.parameters["observers"]
        self.match_timeout = config.parameters["match_timeout"]
        self.k = 0
        self.running = False
        self.u_last = 0.0          # last valid u (applied when a u is rejected / missing)
        self.u_fresh = False       # a new u arrived since the last real-time tick
        self.late_controls = 0
        self.missed_steps = 0
        self.watchdog_trips = 0
        self.command_timeout = config.parameters["command_timeout"]
        self._last_u_s: float | None = None     # monotonic time of the last valid u (real time)
        self._motor_off = False
        self.latencies_us = Histogram(width=10.0, bins=10_000)     # 10 µs bins to 100 ms: fixed memory
        self._last_publish_ns = None
        self._timer = None
        self._t0 = None
        self.names = list(self.plant.model.output_names) + ["u_applied"]
        self.pub_measurement = self.create_publisher(JointState, _MEASUREMENT.relative, topic_qos(_MEASUREMENT.name))
        self.pub_theta = self.create_publisher(Float64, _THETA.relative, topic_qos(_THETA.name))
        self.pub_clock = (self.create_publisher(Clock, _CLOCK.relative, topic_qos(_CLOCK.name))
                          if self.mode == "lockstep" else None)
        self.u_seq = SequenceCheck(self, _U.name)
        self.u_guard = NanGuard(self, _U.name, "applying the last valid u instead")
        self.u_gate = InputGate(self, _U.name, self.mode == "lockstep", "motor off (u = 0)")
        self.u_gate.subscription = self.create_subscription(Float64, _U.relative, self.on_u, topic_qos(_U.name))

    # -- life cycle --------------------------------------------------------------------------
    def start(self, executor):
        pubs = [(self.pub_measurement, readers(_MEASUREMENT, observers=self.observers)),
                (self.pub_theta, readers(_THETA, observers=self.observers))]
        if self.pub_clock is not None:
            pubs.append((self.pub_clock, readers(_CLOCK, observers=self.observers)))
        peers = ({pub: topic.subscribers for pub, topic in ((self.pub_measurement, _MEASUREMENT), (self.pub_theta, _THETA),
                                                           (self.pub_clock, _CLOCK)) if pub is not None}
                 if self.mode == "lockstep" else None)
        wait_until_matched(self, executor, pubs, self.match_timeout, peers=peers)
        if self.mode == "realtime":      # a controller exists (discovery only: no message awaited)
            wait_until_matched(self, executor, [], self.match_timeout, inputs=[(self.u_gate.subscription, 1)])
        self.running = True
        self.get_logger().info(f"{self.mode} run of {self.steps} steps (Ts = {self.sample_time:g} s) started")
        if self.mode == "lockstep":
            self.publish_clock(0)
        if self.mode == "realtime" or self.u_fresh:   # real time: the timer runs from now on;
            self.begin()                              # lockstep: u(0) came while matching

    def report(self) -> dict:
        """What the plant measured: steps, late controls, rejected u, control latency."""
        return {"mode": self.mode, "ticks": self.k, "late_controls": self.late_controls,
                "rejected_u": self.u_guard.rejected, "refused_u": self.u_gate.refused,
                "missed_steps": self.missed_steps, "watchdog_trips": self.watchdog_trips, "control_latency_us": self.latencies_us.percentiles()}

    def finish(self):
        if self.mode == "realtime":
            print(f"[plant] realtime statistics: {json.dumps(self.report())}", file=sys.stderr, flush=True)
        if self.context.ok():
            try:
                for pub in (self.pub_measurement, self.pub_theta):
                    pub.wait_for_all_acked(Duration(seconds=1.0))
            except Exception:  # noqa: BLE001 - the context went down under us (signal): nothing to flush
                pass

    # -- stepping ----------------------------------------------------------------------------
    def publish_clock(self, k: int):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(k * self.step_ns, 1_000_000_000)
        self.pub_clock.publish(msg)

    def on_u(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.u_gate.admit(info):
            if self.mode == "realtime":
                self.u_last = 0.0          # two controllers: neither is obeyed, the motor is off
                self._last_u_s = None
            return
        self.u_seq(info)
        value = msg.data
        if self.u_guard.accept(value):
            self.u_last = value
            if self.mode == "realtime":
                self._last_u_s = time.monotonic()
                if self._last_publish_ns is not None and not self.u_fresh:
                    self.latencies_us.add((time.monotonic_ns() - self._last_publish_ns) / 1e3)
            self.u_fresh = True
        if self.running and self.mode == "lockstep":
            self.step(self.u_last)

    def begin(self):
        """Step on the u just received (lockstep), or start the wall-clock loop (real time)."""
        if self.mode == "lockstep":
            self.step(self.u_last)
        elif self._timer is None:
            self._timer = self.create_timer(self.sample_time, self.on_tick)
            self.on_tick()

    def on_tick(self):
        """One step per tick of the wall clock (t_k = t_0 + k Ts). A tick late by more than a
        period skips the samples it missed (counted, the schedule moves on) instead of replaying
        them with a stale u; the watchdog turns the motor off while u is missing."""
        if not self.running:
            return
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = now
        missed = int((now - self._t0) / self.sample_time) - self.k
        if missed > 0:
            self.missed_steps += missed
            self._t0 += missed * self.sample_time
            if missed >= 10:
                self.get_logger().warning(f"stalled for {missed} periods: skipped to now (never replayed "
                                          f"with a stale u); {self.missed_steps} steps missed in all")
        self.step(self.watchdog(now))

    def watchdog(self, now: float) -> float:
        """The u to apply now: the latest valid one, or 0 (motor off) after ``command_timeout``."""
        if self.k > 0 and not self.u_fresh:
            self.late_controls += 1
        self.u_fresh = False
        timed_out = self._last_u_s is None or now - self._last_u_s > self.command_timeout
        if timed_out and not self._motor_off:
            self._motor_off = True
            if self._last_u_s is not None:
                self.watchdog_trips += 1
                self.get_logger().error(f"no valid u for {now - self._last_u_s:.3f} s (> command_timeout "
                                        f"{self.command_timeout:g} s): motor off (u = 0) until u returns")
        elif not timed_out and self._motor_off:
            self._motor_off = False
            self.get_logger().info("u is back: applying it")
        return 0.0 if timed_out else self.u_last

    def step(self, u: float):
        """One plant step k with u(k): publish /measurement(k), /theta(k) (then /clock(t_{k+1}))."""
        if self.k >= self.steps:
            if self.running:
                self.running = False
                if self._timer is not None:
                    self._timer.cancel()
                self.get_logger().info(f"experiment complete after {self.k} steps")
            return
        u_applied, y, theta = self.plant.step(np.array([u]))
        k = self.k
        self.k = k + 1
        meas = JointState()
        if self.mode == "lockstep":
            meas.header.stamp.sec, meas.header.stamp.nanosec = divmod(k * self.step_ns, 1_000_000_000)
        else:
            meas.header.stamp = self.get_clock().now().to_msg()
        meas.name = self.names
        meas.position = [float(v) for v in y[0]] + [float(u_applied[0])]
        self.pub_measurement.publish(meas)
        self._last_publish_ns = time.monotonic_ns()
        th = float(theta[0])
        self.pub_theta.publish(Float64(data=th))
        if not math.isfinite(th) or abs(th) > self.tilt_limit:
            self.running = False
            self.get_logger().error(
                f"tilt limit exceeded: |theta| = {abs(th):.4g} rad > tilt_limit {self.tilt_limit:g} at step {k}; "
                "stopping the plant")
            for pub in (self.pub_measurement, self.pub_theta):
                pub.wait_for_all_acked(Duration(seconds=2.0))
            raise NodeExit(TILT_EXIT_STATUS, "tilt limit exceeded")
        if self.mode == "lockstep" and self.k < self.steps:
            self.publish_clock(self.k)
        elif self.mode == "lockstep":
            self.step(0.0)   # logs completion


def main(args=None):
    main_for(PlantNode, args)


if __name__ == "__main__":
    main()
