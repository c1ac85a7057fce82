"""``plant`` node: wires the plant loop (:mod:`...core.plant_loop`) to its topics.

The loop holds the behaviour: a driver (``plant.driver``: the simulated WHEEL model behind the
true dead-zone by default, :mod:`...core.driver`) behind one safety layer (watchdog, saturation,
tilt stop, stall policy, statistics), on the pacing of ``mode``:

Lockstep: one step per /u message (the next of the controller's publications): y(k), θ(k),
then /clock(t_{k+1}) (the plant owns sim time, t_k = k·round(Ts·1e9) ns).

Real time, as a robot driver: once its readers are discovered the plant steps on its own thread
at absolute deadlines t_0 + k·Ts (:mod:`..realtime`), whatever the others do, applying the latest
valid u (a step without a new u counts as a late control); the watchdog, the stall policy and
saturation are the loop's.

Publishes /measurement (JointState: name = the driver's output_names + ["u_applied"]) and
/theta, subscribes /u, and in real time /u_stamped (the same u stamped with the measurement it
answers: followed while it arrives, so lateness counts from the stamp; plain /u otherwise). Stops after ``simulation.t_end`` and idles; exits with status 3 when
|θ| exceeds ``tilt_limit``.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ...core.driver import load_driver
from ...core.loop import plant_model
from ...core.plant_loop import PACINGS, TILT_EXIT_STATUS, PlantLoop, TiltStop
from ...core.topology import BY_NAME, readers
from ..executor import can_take, take_queued
from ..guards import InputGate, NanGuard, SequenceCheck
from ..intra_process import IntraProcessBus, create_publisher, create_subscription
from ..lifecycle import NodeExit, lockstep_peers, main_for, runtime_log, wait_until_matched
from ..parameters import declare_node_parameters
from ..qos import command_reader_qos, topic_qos
from ..realtime import GcSafePoint, PeriodicSchedule, configure_node_realtime, set_timer_slack

_MEASUREMENT, _THETA, _CLOCK, _U, _U_STAMPED = (BY_NAME[t] for t in ("/measurement", "/theta", "/clock", "/u",
                                                                    "/u_stamped"))


class PlantNode(Node):
    NODE_NAME = "plant"

    def __init__(self, intra_process: IntraProcessBus | None = None):
        super().__init__(self.NODE_NAME)
        self.config = config = declare_node_parameters(self, "plant")
        self.mode = config.mode
        if intra_process is not None:        # composed (graph_container --use-intra-process-comms)
            intra_process.join(self, self.mode)
        self.driver = load_driver(config, outputs=len(plant_model(config).output_names))
        self.loop = loop = PlantLoop(config, self.driver, self, runtime_log(self))
        self.pacing = pacing = PACINGS[self.mode](loop)
        self.steps = config.steps
        self.sample_time = config.sample_time
        self.step_ns = loop.step_ns
        self.observers = config.parameters["observers"]
        self.match_timeout = config.parameters["match_timeout"]
        # publications made, per topic, counted as each publish() returns: a stop that shuts the
        # context down between a step's two publications leaves k ahead of what went out
        self.published = {_MEASUREMENT.name: 0, _THETA.name: 0}
        self.names = loop.names
        self._next_meas: JointState | None = None
        # real time: the loop thread (begin/_run_loop)
        self._loop_thread: threading.Thread | None = None
        self._loop_exit: BaseException | None = None
        self._exit_guard = self.create_guard_condition(self._raise_loop_exit) if pacing.takes_commands else None
        self._gc_point: GcSafePoint | None = None
        self.realtime_setup: dict | None = None
        self.pub_measurement = create_publisher(self, intra_process, JointState, _MEASUREMENT,
                                                topic_qos(_MEASUREMENT.name))
        self.pub_theta = create_publisher(self, intra_process, Float64, _THETA, topic_qos(_THETA.name))
        self.pub_clock = (create_publisher(self, intra_process, Clock, _CLOCK, topic_qos(_CLOCK.name))
                          if pacing.lockstep else None)
        self.u_seq = SequenceCheck(self, _U.name)
        self.u_guard = NanGuard(self, _U.name, "applying the last valid u instead")
        self.u_gate = InputGate(self, _U.name, pacing.lockstep, "fallback stabiliser in charge" if loop.fallback
                                is not None else "motor off (u = 0)",   # fail over to another u only
                                live_s=max(loop.command_timeout, 0.1))  # once the watchdog would
        # Real time: the loop thread takes every u that has arrived just before it applies one
        # (take_commands), as a robot driver reads its command buffer on its own clock; the
        # executor leaves this reader alone, and the reader is best effort (command_reader_qos:
        # after a SIGSTOP/SIGCONT of the plant a reliable one held every later u back behind a
        # lost sample, and the stale u tipped the robot over, CI).
        self._take_lock = threading.Lock()        # on_u one caller at a time (executors other than lean take too)
        self._wall_offset_ns = time.time_ns() - time.monotonic_ns()
        # (on an rclpy whose internals are unknown, executor.can_take(): the executor delivers /u)
        taken = pacing.takes_commands and can_take()
        callback = self._on_u_taken if pacing.takes_commands else self.on_u
        self.sub_u = self.u_gate.subscription = create_subscription(self, intra_process, Float64, _U, callback,
                                                                    command_reader_qos(_U.name, self.mode))
        # Real time: /u_stamped, the same u with the stamp of the measurement it answers (the
        # pacing decides: core.command_stamp); the same gate, guard and reader QoS as /u.
        self.sub_u_stamped = None
        if pacing.takes_commands:
            self.u_stamped_seq = SequenceCheck(self, _U_STAMPED.name)
            self.u_stamped_guard = NanGuard(self, _U_STAMPED.name, "applying the last valid u instead")
            self.u_stamped_gate = InputGate(self, _U_STAMPED.name, False, "plain /u, else the watchdog",
                                            live_s=max(loop.command_timeout, 0.1))
            callback = self._on_u_stamped_taken
            self.sub_u_stamped = self.u_stamped_gate.subscription = create_subscription(
                self, intra_process, JointState, _U_STAMPED, callback, command_reader_qos(_U_STAMPED.name, self.mode))
        if taken:
            self.sub_u.taken_by_owner = True      # LeanExecutor: not in its wait set
            self.sub_u_stamped.taken_by_owner = True
            pacing.take_commands = self._take_commands

    @property
    def running(self) -> bool:
        return self.loop.running

    @running.setter
    def running(self, value: bool) -> None:
        self.loop.running = value

    @property
    def k(self) -> int:
        return self.loop.k

    # -- life cycle --------------------------------------------------------------------------
    def start(self, executor):
        pubs = [(self.pub_measurement, readers(_MEASUREMENT, observers=self.observers)),
                (self.pub_theta, readers(_THETA, observers=self.observers))]
        if self.pub_clock is not None:
            pubs.append((self.pub_clock, readers(_CLOCK, observers=self.observers)))
        peers = (lockstep_peers(self, [(self.pub_measurement, _MEASUREMENT.subscribers),
                                       (self.pub_theta, _THETA.subscribers), (self.pub_clock, _CLOCK.subscribers)])
                 if self.pacing.lockstep else None)
        wait_until_matched(self, executor, pubs, self.match_timeout, peers=peers)
        if self.pacing.takes_commands:      # a controller exists (discovery only: no message awaited)
            wait_until_matched(self, executor, [], self.match_timeout, inputs=[(self.u_gate.subscription, 1)])
        self.get_logger().info(f"{self.mode} run of {self.steps} steps (Ts = {self.sample_time:g} s) started")
        try:                                      # lockstep: u(0) came while matching
            self.pacing.start()
        except TiltStop as exc:
            raise NodeExit(TILT_EXIT_STATUS, str(exc)) from None
        if self.pacing.takes_commands:
            self.begin()

    def report(self) -> dict:
        """What the plant measured: steps, late controls, rejected u, control latency."""
        report = {"mode": self.mode, **self.loop.report(), "rejected_u": self.u_guard.rejected,
                  "refused_u": self.u_gate.refused, "published": dict(self.published),
                  "driver": self.config.parameters["plant.driver"]}
        if self.pacing.takes_commands:
            report.update(self.realtime_report(), rejected_u_stamped=self.u_stamped_guard.rejected,
                          refused_u_stamped=self.u_stamped_gate.refused)
        return report

    def realtime_report(self) -> dict:
        """Real time: the loop's distributions (:meth:`PlantLoop.realtime_report`), what
        configure_realtime did, collections at the safe point."""
        return {**self.loop.realtime_report(), "realtime_setup": self.realtime_setup,
                "gc_collections": self._gc_point.collections if self._gc_point is not None else None}

    def finish(self):
        if self.pacing.takes_commands:
            self.stop_loop()
            summary = {key: value for key, value in self.report().items()
                       if key not in ("histograms", "late_at_ns", "stalls_at")}
            print(f"[plant] realtime statistics: {json.dumps(summary)}", file=sys.stderr, flush=True)
        self.driver.close()
        if self.context.ok():
            try:
                for pub in (self.pub_measurement, self.pub_theta):
                    pub.wait_for_all_acked(Duration(seconds=1.0))
            except Exception:  # noqa: BLE001 - the context went down under us (signal): nothing to flush
                pass

    # -- the loop's outputs (core.plant_loop.PlantOutputs) ---------------------------------------
    def publish_clock(self, k: int):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(k * self.step_ns, 1_000_000_000)
        self.pub_clock.publish(msg)

    def publish_measurement(self, y, u_applied: float, stamp_ns: int) -> None:
        meas = self._next_meas
        if meas is None:
            meas = JointState()
            meas.name = self.names
        else:
            self._next_meas = None
        meas.header.stamp.sec, meas.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        meas.position = [*y, u_applied]
        self.pub_measurement.publish(meas)
        self.published[_MEASUREMENT.name] += 1

    def publish_theta(self, theta: float) -> None:
        self.pub_theta.publish(Float64(data=theta))
        self.published[_THETA.name] += 1

    def prepare_messages(self) -> None:
        """Real time, before the next deadline: the next /measurement message."""
        meas = JointState()
        meas.name = self.names
        self._next_meas = meas
        self._wall_offset_ns = time.time_ns() - time.monotonic_ns()     # u's reception stamps: monotonic

    def flush(self) -> None:
        for pub in (self.pub_measurement, self.pub_theta):
            pub.wait_for_all_acked(Duration(seconds=2.0))

    # -- /u --------------------------------------------------------------------------------------
    def step(self, u: float):
        """One lockstep step with u (the pacing's): θ(k), measurement(k), /clock(t_{k+1})."""
        try:
            self.pacing.step(u)
        except TiltStop as exc:
            raise NodeExit(TILT_EXIT_STATUS, str(exc)) from None

    def _take_commands(self) -> int:
        """Real time, loop thread, just before a tick applies u: handle every u that has arrived
        since the last tick, in arrival order (the newest is applied). Returns how many."""
        return take_queued(self.sub_u_stamped) + take_queued(self.sub_u)     # stamped first: /u repeats it

    def _on_u_taken(self, msg: Float64, info):
        """Real time: on_u one caller at a time (the loop thread, and an executor other than the
        lean one, which takes /u too)."""
        with self._take_lock:
            self.on_u(msg, info)

    def _on_u_stamped_taken(self, msg: JointState, info):
        with self._take_lock:
            self.on_u_stamped(msg, info)

    def on_u_stamped(self, msg: JointState, info):
        """Real time: u = effort[0], answering the measurement stamped header.stamp."""
        effort = list(msg.effort)
        value = effort[0] if len(effort) == 1 else math.nan     # any other shape: rejected as invalid
        if not self.u_stamped_gate.admit(info, value):
            return
        self.u_stamped_seq(info)
        received = info.get("received_timestamp") if info else None
        arrived_ns = received - self._wall_offset_ns if received else None
        stamp = msg.header.stamp
        try:
            self.pacing.command_stamped(value if self.u_stamped_guard.accept(value) else None,
                                        stamp.sec * 1_000_000_000 + stamp.nanosec, arrived_ns)
        except TiltStop as exc:
            raise NodeExit(TILT_EXIT_STATUS, str(exc)) from None

    def on_u(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.u_gate.admit(info, msg.data):    # another publisher's u: refused, never applied
            return
        self.u_seq(info)
        value = msg.data
        # when the u reached this process (the reader's reception stamp, system clock), not when
        # it was taken: the control latency and the watchdog count from there
        received = info.get("received_timestamp") if info else None
        arrived_ns = received - self._wall_offset_ns if received else None
        try:
            self.pacing.command(value if self.u_guard.accept(value) else None, arrived_ns)
        except TiltStop as exc:
            raise NodeExit(TILT_EXIT_STATUS, str(exc)) from None

    # -- real time: the loop thread --------------------------------------------------------------
    def begin(self):
        """Start the real-time loop thread."""
        if self._loop_thread is not None:
            return
        gc_in_loop = self.config.parameters["realtime.gc"] == "freeze"
        # sets self.realtime_setup; logs each line
        configure_node_realtime(self, loop_gc="after each step" if gc_in_loop else "")
        self._gc_point = GcSafePoint() if gc_in_loop else None
        if self._gc_point is not None:
            self.pacing.between_steps = self._gc_point
        self.get_logger().info(
            "real time: " + ("y(k) and theta(k) are ready before each deadline (the driver prepares them): a "
                             "tick applies u and publishes" if getattr(self.driver, "can_prepare", False) else
                             "y(k) is read from the driver at the tick"))
        self._loop_thread = threading.Thread(target=self._run_loop, name="plant-realtime-loop", daemon=True)
        self._loop_thread.start()

    def stop_loop(self, timeout_s: float = 1.0) -> None:
        """End the real-time loop thread (SIGINT/SIGTERM, exit) within about one period."""
        self.pacing.stop()
        thread = self._loop_thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    def _raise_loop_exit(self):
        """Executor thread (guard condition): end the process the way the loop thread asked (tilt: 3)."""
        if self._loop_exit is not None:
            raise self._loop_exit

    def _run_loop(self):
        """The real-time loop thread: :meth:`RealtimePacing.run` on a :class:`PeriodicSchedule`;
        whatever ends it ends the process, said (the set-up too)."""
        try:
            self._wall_offset_ns = time.time_ns() - time.monotonic_ns()
            schedule = PeriodicSchedule(self.step_ns, int(round(self.config.parameters["realtime.wake_margin"] * 1e9)))
            self.get_logger().info(f"real time: {set_timer_slack()}")
            self.pacing.run(schedule)
        except TiltStop as exc:
            self._forward_exit(NodeExit(TILT_EXIT_STATUS, str(exc)))
        except NodeExit as exc:
            self._forward_exit(exc)
        except Exception as exc:  # noqa: BLE001 - the context went down under a publish (signal): a clean stop
            if self.context.ok() and not self.pacing.stop_event.is_set():
                self._forward_exit(exc)

    def _forward_exit(self, exc: BaseException) -> None:
        self._loop_exit = exc
        try:
            self._exit_guard.trigger()
        except Exception:  # noqa: BLE001 - shutting down already
            pass


def main(args=None):
    main_for(PlantNode, args)


if __name__ == "__main__":
    main()
