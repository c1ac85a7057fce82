"""``plant`` node: the WHEEL model behind the true dead-zone (core :class:`WheelPlant`).

Lockstep: one step per /u message (the next of the controller's publications): y(k), θ(k),
then /clock(t_{k+1}) (the plant owns sim time, t_k = k·round(Ts·1e9) ns).

Real time, as a robot driver: once its readers are discovered the plant steps on its own thread
at absolute deadlines t_0 + k·Ts (:mod:`..realtime`), whatever the others do, applying the latest
valid u (a step without a new u counts as a late control). A watchdog applies u = 0 (motor off) while no valid u has arrived for
``command_timeout`` and says so once; after a stall (the process paused, a tick late by more
than a period) it does not replay the missed steps with a stale u: it skips to the current
time and counts them (``missed_steps`` in its report). u is saturated at ``actuator_limit``.

Stops after ``simulation.t_end`` and idles; exits with status 3 when |θ| exceeds ``tilt_limit``.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ...core.dead_zone import dead_zone
from ...core.loop import build_plant
from ...core.summary import Histogram
from ...core.topology import BY_NAME, readers
from ..executor import take_queued
from ..guards import InputGate, NanGuard, SequenceCheck
from ..intra_process import IntraProcessBus, create_publisher, create_subscription
from ..lifecycle import NodeExit, lockstep_peers, main_for, wait_until_matched
from ..parameters import declare_node_parameters
from ..qos import command_reader_qos, topic_qos
from ..realtime import GcSafePoint, PeriodicSchedule, configure_node_realtime, set_timer_slack, silence_start_after_stall

TILT_EXIT_STATUS = 3
#: Real time: late controls and stalls whose times the report keeps (the counts go on).
EVENTS_KEPT = 1000
_MEASUREMENT, _THETA, _CLOCK, _U = (BY_NAME[t] for t in ("/measurement", "/theta", "/clock", "/u"))


class PlantNode(Node):
    NODE_NAME = "plant"

    def __init__(self, intra_process: IntraProcessBus | None = None):
        super().__init__(self.NODE_NAME)
        self.config = config = declare_node_parameters(self, "plant")
        self.mode = config.mode
        if intra_process is not None:        # composed (graph_container --use-intra-process-comms)
            intra_process.join(self, self.mode)
        self.plant = build_plant(config)
        self.sample_time = config.sample_time
        self.step_ns = int(round(self.sample_time * 1e9))
        self.steps = config.steps
        self.tilt_limit = config.plant.tilt_limit
        self.observers = config.parameters["observers"]
        self.match_timeout = config.parameters["match_timeout"]
        self.k = 0
        # publications made, per topic, counted as each publish() returns: a stop that shuts the
        # context down between a step's two publications leaves k ahead of what went out
        self.published = {_MEASUREMENT.name: 0, _THETA.name: 0}
        self.running = False
        self.u_last = 0.0          # last valid u (applied when a u is rejected / missing)
        self.u_fresh = False       # a new u arrived since the last real-time tick
        self.late_controls = 0
        self.missed_steps = 0
        # real time: when (CLOCK_MONOTONIC ns, shared by every process here) the first
        # EVENTS_KEPT late controls and stalls (tick, periods missed) happened, for bench graph
        self.late_at_ns: list[int] = []
        self.stalls_at: list[tuple[int, int]] = []
        self.watchdog_trips = 0
        self.command_timeout = config.parameters["command_timeout"]
        self._last_u_s: float | None = None     # monotonic time of the last valid u (real time)
        self._asking_since_s = 0.0               # the loop started or resumed after a stall of its own
        self._motor_off = False
        self._u_seen = False                     # real time: the first valid u was said once
        self.latencies_us = Histogram(width=10.0, bins=10_000)     # 10 µs bins to 100 ms: fixed memory
        self._last_publish_ns = None
        # real time: the loop thread (begin/_run_loop) and what it shares with on_u (executor thread)
        self._loop_thread: threading.Thread | None = None
        self._stop_loop = threading.Event()
        self._u_lock = threading.Lock()           # u_last, u_fresh, _last_u_s, _last_publish_ns, latencies
        self._loop_exit: BaseException | None = None
        self._exit_guard = self.create_guard_condition(self._raise_loop_exit) if self.mode == "realtime" else None
        self.lateness_us = Histogram(width=1.0, bins=100_000)     # tick vs its deadline t0 + k Ts, 1 µs bins
        self.send_jitter_us = Histogram(width=1.0, bins=100_000)  # |Δt − Ts| of the /measurement publications
        self._gc_point: GcSafePoint | None = None
        self.realtime_setup: dict | None = None
        self.names = list(self.plant.model.output_names) + ["u_applied"]
        self.pub_measurement = create_publisher(self, intra_process, JointState, _MEASUREMENT,
                                                topic_qos(_MEASUREMENT.name))
        self.pub_theta = create_publisher(self, intra_process, Float64, _THETA, topic_qos(_THETA.name))
        self.pub_clock = (create_publisher(self, intra_process, Clock, _CLOCK, topic_qos(_CLOCK.name))
                          if self.mode == "lockstep" else None)
        self.u_seq = SequenceCheck(self, _U.name)
        self.u_guard = NanGuard(self, _U.name, "applying the last valid u instead")
        self.u_gate = InputGate(self, _U.name, self.mode == "lockstep", "motor off (u = 0)")
        # Real time: the loop thread takes every u that has arrived just before it applies one
        # (_take_commands), as a robot driver reads its command buffer on its own clock; the
        # executor leaves this reader alone, and the reader is best effort (command_reader_qos:
        # after a SIGSTOP/SIGCONT of the plant a reliable one held every later u back behind a
        # lost sample, and the stale u tipped the robot over, CI).
        self._take_lock = threading.Lock()        # on_u one caller at a time (executors other than lean take too)
        self._wall_offset_ns = time.time_ns() - time.monotonic_ns()
        callback = self._on_u_realtime if self.mode == "realtime" else self.on_u
        self.sub_u = self.u_gate.subscription = create_subscription(self, intra_process, Float64, _U, callback,
                                                                    command_reader_qos(_U.name, self.mode))
        if self.mode == "realtime":
            self.sub_u.taken_by_owner = True      # LeanExecutor: not in its wait set

    # -- life cycle --------------------------------------------------------------------------
    def start(self, executor):
        pubs = [(self.pub_measurement, readers(_MEASUREMENT, observers=self.observers)),
                (self.pub_theta, readers(_THETA, observers=self.observers))]
        if self.pub_clock is not None:
            pubs.append((self.pub_clock, readers(_CLOCK, observers=self.observers)))
        peers = (lockstep_peers(self, [(self.pub_measurement, _MEASUREMENT.subscribers),
                                       (self.pub_theta, _THETA.subscribers), (self.pub_clock, _CLOCK.subscribers)])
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
        report = {"mode": self.mode, "ticks": self.k, "late_controls": self.late_controls,
                "rejected_u": self.u_guard.rejected, "refused_u": self.u_gate.refused,
                "missed_steps": self.missed_steps, "watchdog_trips": self.watchdog_trips,
                "control_latency_us": self.latencies_us.percentiles(),
                "published": dict(self.published)}
        if self.mode == "realtime":
            report.update(self.realtime_report())
        return report

    def realtime_report(self) -> dict:
        """Real time: distributions (p50 … p99.9, max, and the histogram's non-empty bins) of the
        control latency, of each tick's lateness against t_0 + k Ts and of the send period jitter
        |Δt − Ts| of /measurement; what configure_realtime did; collections at the safe point."""
        return {"control_latency_us": self.latencies_us.distribution(),
                "tick_lateness_us": self.lateness_us.distribution(),
                "send_period_jitter_us": self.send_jitter_us.distribution(),
                "histograms": {"control_latency_us": self.latencies_us.sparse(),
                               "tick_lateness_us": self.lateness_us.sparse(),
                               "send_period_jitter_us": self.send_jitter_us.sparse()},
                "late_at_ns": self.late_at_ns, "stalls_at": self.stalls_at,
                "realtime_setup": self.realtime_setup,
                "gc_collections": self._gc_point.collections if self._gc_point is not None else None}

    def finish(self):
        if self.mode == "realtime":
            self.stop_loop()
            summary = {key: value for key, value in self.report().items()
                       if key not in ("histograms", "late_at_ns", "stalls_at")}
            print(f"[plant] realtime statistics: {json.dumps(summary)}", file=sys.stderr, flush=True)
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

    def _take_commands(self) -> int:
        """Real time, loop thread, just before a tick applies u: handle every u that has arrived
        since the last tick, in arrival order (the newest is applied). Returns how many."""
        return take_queued(self.sub_u)

    def _on_u_realtime(self, msg: Float64, info):
        """Real time: on_u one caller at a time (the loop thread, and an executor other than the
        lean one, which takes /u too)."""
        with self._take_lock:
            self.on_u(msg, info)

    def on_u(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.u_gate.admit(info):
            if self.mode == "realtime":
                with self._u_lock:
                    self.u_last = 0.0      # two controllers: neither is obeyed, the motor is off
                    self._last_u_s = None
            return
        self.u_seq(info)
        value = msg.data
        if self.u_guard.accept(value):
            if self.mode == "realtime":
                # when the u reached this process (the reader's reception stamp, system clock),
                # not when it was taken: the control latency and the watchdog count from there
                received = info.get("received_timestamp") if info else None
                arrived_ns = received - self._wall_offset_ns if received else time.monotonic_ns()
                if not self._u_seen:
                    self._u_seen = True
                    self.get_logger().info("first u received: the loop is closed")
                with self._u_lock:
                    self.u_last = value
                    self._last_u_s = arrived_ns / 1e9
                    published = self._last_publish_ns
                    # fresh: the answer to the last measurement (it arrived after that was sent)
                    if published is not None and arrived_ns >= published and not self.u_fresh and self.running:
                        latency = (arrived_ns - published) / 1e3
                        self.latencies_us.add(latency)
                        self.u_fresh = True
                    elif published is None:
                        self.u_fresh = True
            else:
                self.u_last = value
                self.u_fresh = True
        if self.running and self.mode == "lockstep":
            self.step(self.u_last)

    def begin(self):
        """Step on the u just received (lockstep), or start the real-time loop thread."""
        if self.mode == "lockstep":
            self.step(self.u_last)
        elif self._loop_thread is None:
            gc_in_loop = self.config.parameters["realtime.gc"] == "freeze"
            # sets self.realtime_setup; logs each line
            configure_node_realtime(self, loop_gc="after each step" if gc_in_loop else "")
            self._gc_point = GcSafePoint() if gc_in_loop else None
            self._y_ahead = self._outputs_ahead()
            self._u_array = np.zeros(1)
            self.get_logger().info(
                "real time: " + ("y(k) = C x(k) and theta(k) are ready before each deadline (no feedthrough, "
                                 "no noise): a tick applies u and publishes" if self._y_ahead else
                                 "y(k) depends on u(k) here (feedthrough D != 0 or noise): computed at the tick"))
            self._loop_thread = threading.Thread(target=self._run_loop, name="plant-realtime-loop", daemon=True)
            self._loop_thread.start()

    def _outputs_ahead(self) -> bool:
        """y(k), θ(k) and D_δ(u(k)) can be had before u(k) without changing a single value:
        no feedthrough (y = C x), no sensor noise (measure() draws none), no input noise."""
        plant = self.plant
        return (not plant.model.has_feedthrough and not plant.measurement_noise_std
                and not plant.process_noise_std)

    def stop_loop(self, timeout_s: float = 1.0) -> None:
        """End the real-time loop thread (SIGINT/SIGTERM, exit) within about one period."""
        self._stop_loop.set()
        thread = self._loop_thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    def _raise_loop_exit(self):
        """Executor thread (guard condition): end the process the way the loop thread asked (tilt: 3)."""
        if self._loop_exit is not None:
            raise self._loop_exit

    def _run_loop(self):
        """The real-time loop thread: one step per absolute deadline t_k = t_0 + k Ts (see
        :class:`~deadzone_es_ros.ros.realtime.PeriodicSchedule`). A wake-up late by a whole period
        or more skips the samples it missed (counted, the schedule moves on) instead of replaying
        them with a stale u; the watchdog turns the motor off while u is missing."""
        stopping = self._stop_loop.is_set
        should_stop = lambda: stopping() or not self.running     # noqa: E731
        try:                # the set-up too: whatever ends this thread ends the process, said
            schedule = PeriodicSchedule(self.step_ns, int(round(self.config.parameters["realtime.wake_margin"] * 1e9)))
            self.get_logger().info(f"real time: {set_timer_slack()}")
            self._prepare()
            while not should_stop():
                tick = schedule.wait(should_stop)
                if tick is None:
                    break
                if self.k == 0:            # the controller's silence counts from the first tick
                    self._asking_since_s = tick.now_ns / 1e9
                elif tick.missed:
                    # the plant itself was away (a stall of this process): the controller answers
                    # measurements, so the periods skipped are no silence of its own
                    with self._u_lock:
                        last_u_s = self._last_u_s
                    self._asking_since_s = silence_start_after_stall(
                        self._asking_since_s, last_u_s, tick.missed * self.sample_time, tick.now_ns / 1e9)
                self.on_tick(tick)
                # after the publication, long before the next deadline: bookkeeping, logs, GC, next messages
                if tick.missed:
                    self.missed_steps += tick.missed
                    if len(self.stalls_at) < EVENTS_KEPT:
                        self.stalls_at.append((tick.now_ns, tick.missed))
                    if tick.missed >= 10:
                        self.get_logger().warning(
                            f"stalled for {tick.missed} periods: skipped to now (never replayed with a stale u); "
                            f"{self.missed_steps} steps missed in all")
                if self._gc_point is not None:
                    self._gc_point()
                self._prepare()
        except NodeExit as exc:
            self._forward_exit(exc)
        except Exception as exc:  # noqa: BLE001 - the context went down under a publish (signal): a clean stop
            if self.context.ok() and not stopping():
                self._forward_exit(exc)

    def _forward_exit(self, exc: BaseException) -> None:
        self._loop_exit = exc
        try:
            self._exit_guard.trigger()
        except Exception:  # noqa: BLE001 - shutting down already
            pass

    def _prepare(self):
        """Work for the next tick done before its deadline: the messages, θ(k), and y(k) = C x(k)
        where it does not depend on u(k) (:meth:`_outputs_ahead`)."""
        meas = JointState()
        meas.name = self.names
        self._next_meas = meas
        self._next_theta = float(self.plant.theta[0])
        self._next_y = [float(v) for v in self.plant.measure()[0]] if self._y_ahead else None
        self._theta_msg = Float64(data=self._next_theta)
        self._wall_offset_ns = time.time_ns() - time.monotonic_ns()     # stamps: the deadline in ROS time

    def on_tick(self, tick):
        """Step k at its deadline: apply u(k) (the watchdog's), publish /measurement(k) stamped with
        t_k and /theta(k); then advance the state. |θ| beyond ``tilt_limit`` ends the run (status 3)."""
        self._take_commands()
        u = self.watchdog(tick.now_ns / 1e9)
        if self.k >= self.steps:
            self.running = False
            self.get_logger().info(f"experiment complete after {self.k} steps")
            return
        plant = self.plant
        u_arr = self._u_array
        u_arr[0] = u
        if self._next_y is not None:       # y(k), θ(k) are ready: only D_δ(u(k)) is computed here
            limit = plant.actuator_limit
            u_applied = float(dead_zone(np.minimum(np.maximum(u_arr, -limit), limit), plant.dead_zone_now)[0])
            y, th = self._next_y, self._next_theta
        else:
            applied, y_arr, theta = plant.step(u_arr)
            u_applied, y, th = float(applied[0]), [float(v) for v in y_arr[0]], float(theta[0])
            self._theta_msg.data = th
        meas = self._next_meas
        meas.header.stamp.sec, meas.header.stamp.nanosec = divmod(tick.deadline_ns + self._wall_offset_ns,
                                                                  1_000_000_000)
        meas.position = y + [u_applied]
        k = self.k
        self.k = k + 1
        sent_ns = time.monotonic_ns()
        with self._u_lock:
            previous, self._last_publish_ns = self._last_publish_ns, sent_ns
        published = self.published
        self.pub_measurement.publish(meas)      # the controller answers it: first
        published[_MEASUREMENT.name] += 1
        self.pub_theta.publish(self._theta_msg)
        published[_THETA.name] += 1
        if self._next_y is not None:
            plant.step(u_arr)                   # advance x(k+1) (the outputs it returns were published)
        self._record(tick, sent_ns, previous)
        self.check_tilt(th, k)

    def check_tilt(self, theta: float, k: int) -> None:
        """|θ(k)| beyond ``tilt_limit`` (or non-finite): stop, with θ(k) delivered, status 3."""
        if math.isfinite(theta) and abs(theta) <= self.tilt_limit:
            return
        self.running = False
        self.get_logger().error(
            f"tilt limit exceeded: |theta| = {abs(theta):.4g} rad > tilt_limit {self.tilt_limit:g} at step {k}; "
            "stopping the plant")
        for pub in (self.pub_measurement, self.pub_theta):
            pub.wait_for_all_acked(Duration(seconds=2.0))
        raise NodeExit(TILT_EXIT_STATUS, "tilt limit exceeded")

    def _record(self, tick, sent_ns: int, previous_ns: int | None) -> None:
        late = tick.late_ns / 1e3
        self.lateness_us.add(late)
        if previous_ns is not None and not tick.missed:
            jitter = abs(sent_ns - previous_ns - self.step_ns) / 1e3
            self.send_jitter_us.add(jitter)

    def watchdog(self, now: float) -> float:
        """The u to apply now: the latest valid one, or 0 (motor off) after ``command_timeout``."""
        with self._u_lock:
            fresh, last_u_s, u_last = self.u_fresh, self._last_u_s, self.u_last
            self.u_fresh = False
        if self.k > 0 and not fresh:
            self.late_controls += 1
            if len(self.late_at_ns) < EVENTS_KEPT:
                self.late_at_ns.append(round(now * 1e9))
        # the controller's silence counts from its last u, or from when the plant (re)started asking
        timed_out = last_u_s is None or now - max(last_u_s, self._asking_since_s) > self.command_timeout
        if timed_out and not self._motor_off:
            self._motor_off = True
            if last_u_s is not None:
                self.watchdog_trips += 1
                self.get_logger().error(f"no valid u for {now - last_u_s:.3f} s (> command_timeout "
                                        f"{self.command_timeout:g} s): motor off (u = 0) until u returns")
        elif not timed_out and self._motor_off:
            self._motor_off = False
            self.get_logger().info("u is back: applying it")
        return 0.0 if timed_out else u_last

    def step(self, u: float):
        """One lockstep step k with u(k): publish /theta(k), /measurement(k) stamped t_k, then
        /clock(t_{k+1}) (real time steps in :meth:`on_tick`)."""
        if self.k >= self.steps:
            if self.running:
                self.running = False
                self.get_logger().info(f"experiment complete after {self.k} steps")
            return
        u_applied, y, theta = self.plant.step(np.array([u]))
        k = self.k
        self.k = k + 1
        meas = JointState()
        meas.header.stamp.sec, meas.header.stamp.nanosec = divmod(k * self.step_ns, 1_000_000_000)
        meas.name = self.names
        meas.position = [float(v) for v in y[0]] + [float(u_applied[0])]
        th = float(theta[0])
        # The critical path first: θ → seeker → δ → controller is two hops, the measurement the
        # controller also needs is one.
        published = self.published
        self.pub_theta.publish(Float64(data=th))
        published[_THETA.name] += 1
        self.pub_measurement.publish(meas)
        published[_MEASUREMENT.name] += 1
        self.check_tilt(th, k)
        if self.k < self.steps:
            self.publish_clock(self.k)
        else:
            self.step(0.0)   # logs completion


def main(args=None):
    main_for(PlantNode, args)


if __name__ == "__main__":
    main()
