"""``extremum_seeker`` node: the extremum seeker (core :class:`ExtremumSeeker`, §3.1).

On each θ(k): publishes /delta = δ(k+1) first (the controller waits for it), then
/delta_hat δ̂(k+1), /cost J(k), /gradient ξ(k) (eqs 3.3–3.15), as the topology table lists
them. δ(0) goes out once its publishers are matched (both modes). Real time: θ silent for
``stale_periods``·Ts of wall time freezes adaptation until N fresh samples have refilled the
cost window (the policy is the core seeker's, :meth:`ExtremumSeeker.theta_silent`).
Services ``~/enable`` (SetBool) and ``~/reset`` (Trigger).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from ...core.loop import build_seeker
from ...core.summary import Histogram
from ...io.state_file import StateFileError, read_delta_hat, write_delta_hat
from ...core.topology import BY_NAME, published_by, readers
from ..guards import InputGate, NanGuard, SequenceCheck
from ..intra_process import IntraProcessBus, create_publisher, create_subscription
from ..lifecycle import lockstep_peers, main_for, start_answer_collector, wait_until_matched
from ..parameters import declare_node_parameters
from ..qos import topic_qos

_THETA = BY_NAME["/theta"]
#: What the seeker publishes on each θ, in this order: δ(k+1) first (the controller waits for it).
_OUTPUTS = published_by("extremum_seeker")


class ExtremumSeekerNode(Node):
    NODE_NAME = "extremum_seeker"

    def __init__(self, intra_process: IntraProcessBus | None = None):
        super().__init__(self.NODE_NAME)
        self.config = config = declare_node_parameters(self, "extremum_seeker")
        self.mode = config.mode
        if intra_process is not None:        # composed (graph_container --use-intra-process-comms)
            intra_process.join(self, self.mode)
        self.seeker = build_seeker(config)
        self.ready = False
        self.state_file = config.parameters["extremum_seeker.state_file"]
        self._state_error = False
        if self.state_file:
            kept = read_delta_hat(self.state_file)        # a damaged file: one line, exit 2
            if kept is not None:
                self.seeker.resume(kept)
                self.get_logger().info(f"resumed delta_hat = {float(self.seeker.delta_hat[0]):.6g} from "
                                       f"'{self.state_file}' (~/reset returns to delta_hat(0))")
        self._last_theta_s = None
        # real time: |Δt − Ts| between the θ samples as this node's reader received them (its
        # reception stamps): the period jitter where θ is used, 1 µs bins to 100 ms
        self.theta_jitter_us = Histogram(width=1.0, bins=100_000)
        self._theta_received_ns: int | None = None
        self._theta_sequence: int | None = None
        self._theta_source_ns: int | None = None
        self._period_ns = int(round(config.sample_time * 1e9))
        # publications made, per topic, counted as each publish() returns (see the plant)
        self.published = {topic.name: 0 for topic in _OUTPUTS}
        self.collector = None          # real time, realtime.gc freeze: GC after answers
        if self.mode == "realtime":    # before any publisher is seen (see the controller)
            self.collector = start_answer_collector(self)
        self.last_cost = 0.0
        self.last_gradient = 0.0
        self.outputs = {topic.series: create_publisher(self, intra_process, Float64, topic, topic_qos(topic.name))
                        for topic in _OUTPUTS}
        self.seq_theta = SequenceCheck(self, _THETA.name)
        self.guard_theta = NanGuard(self, _THETA.name, "skipping the sample and holding delta_hat",
                                    valid=self.seeker.accepts)
        self.gate_theta = InputGate(self, _THETA.name, self.mode == "lockstep", "delta_hat is held")
        self.gate_theta.subscription = create_subscription(self, intra_process, Float64, _THETA, self.on_theta,
                                                           topic_qos(_THETA.name))
        self.create_service(SetBool, "~/enable", self.on_enable)
        self.create_service(Trigger, "~/reset", self.on_reset)

    def start(self, executor):
        params = self.config.parameters
        peers = (lockstep_peers(self, [(self.outputs[t.series], t.subscribers) for t in _OUTPUTS])
                 if self.mode == "lockstep" else None)
        wait_until_matched(self, executor, [(self.outputs[topic.series], readers(topic, observers=params["observers"]))
                                            for topic in _OUTPUTS], params["match_timeout"], peers=peers)
        self.ready = True
        self.outputs["delta"].publish(Float64(data=float(self.seeker.delta[0])))     # δ(0)
        self.published[BY_NAME["/delta"].name] += 1
        if self.state_file:
            self.save_state()
            self.create_timer(1.0, self.save_state, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        if self.mode == "realtime":
            steady = RclClock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(min(self.config.seeker.stale_after_s / 2, 0.5), self.check_stale, clock=steady)

    def finish(self):
        if self.state_file:
            self.save_state()

    def save_state(self):
        """Keep δ̂ in the state file; a failure is said once and the loop goes on."""
        try:
            write_delta_hat(self.state_file, float(self.seeker.delta_hat[0]))
            self._state_error = False
        except StateFileError as exc:
            if not self._state_error:
                self._state_error = True
                print(f"extremum_seeker: error: {exc}; the estimate is not kept", file=sys.stderr, flush=True)

    def check_stale(self):
        if self._last_theta_s is None:
            return
        silent = time.monotonic() - self._last_theta_s
        if self.seeker.theta_silent(silent):
            self.get_logger().warning(
                f"/theta silent for {silent:.3f} s (> stale_periods x sample_time = "
                f"{self.config.seeker.stale_after_s:g} s): adaptation frozen at delta_hat = "
                f"{float(self.seeker.delta_hat[0]):.6g} until {self.seeker.refill} fresh samples have arrived")

    def on_theta(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.gate_theta.admit(info, msg.data):
            return
        self.seq_theta(info)
        if not self.ready and self.mode == "lockstep":    # real time: answer whatever arrives
            return
        if self.mode == "realtime":
            self._theta_received(info)
        self._last_theta_s = time.monotonic()
        if self.guard_theta.accept(msg.data):
            refilling = self.seeker.refill > 0
            out = self.seeker.step(np.array([msg.data]))
            if refilling and self.seeker.refill == 0:
                self.get_logger().info("adaptation resumed")
            values = {"delta": float(out.delta[0]), "delta_hat": float(out.delta_hat[0]),
                      "cost": float(out.cost[0]), "gradient": float(out.gradient[0])}
            self.last_cost, self.last_gradient = values["cost"], values["gradient"]
        else:
            values = {"delta": float(self.seeker.skip()[0]),          # hold δ̂, keep the dither phase
                      "delta_hat": float(self.seeker.delta_hat[0]),
                      "cost": self.last_cost, "gradient": self.last_gradient}    # held J, ξ
        outputs, published = self.outputs, self.published
        for topic in _OUTPUTS:
            outputs[topic.series].publish(Float64(data=values[topic.series]))
            published[topic.name] += 1
        if self.collector is not None:
            self.collector.answered()

    def _theta_received(self, info) -> None:
        """Real time: one θ's reception stamp; the interval from the previous one counts when the
        two were consecutive publications sent about one period apart (their source stamps within
        Ts/2 of Ts): a lost sample or a plant that skipped periods is no jitter, as at its side."""
        received_ns = info.get("received_timestamp") if info else None
        if not received_ns:
            return
        sequence = info.get("publication_sequence_number")
        source_ns = info.get("source_timestamp")
        previous = (self._theta_received_ns, self._theta_sequence, self._theta_source_ns)
        self._theta_received_ns, self._theta_sequence, self._theta_source_ns = received_ns, sequence, source_ns
        previous_received, previous_sequence, previous_source = previous
        if previous_received is None:
            return
        if sequence and sequence != (previous_sequence or 0) + 1:
            return                                  # a sample lost between them
        period = self._period_ns
        if source_ns and previous_source and abs(source_ns - previous_source - period) > period // 2:
            return                                  # the plant skipped periods (a stall of its own)
        self.theta_jitter_us.add(abs(received_ns - previous_received - period) / 1e3)

    def report(self) -> dict:
        """What the seeker published per topic (δ(0) once more on /delta) and refused; real time:
        the /theta period jitter as its reader received the samples."""
        jitter = self.theta_jitter_us
        return {"mode": self.mode, "published": dict(self.published), "rejected_theta": self.guard_theta.rejected,
                "refused_theta": self.gate_theta.refused,
                "delta_hat": float(self.seeker.delta_hat[0]),
                "theta_receive_jitter_us": jitter.distribution(),
                "theta_receive_jitter_bins": jitter.sparse()}

    def on_enable(self, request, response):
        self.seeker.set_enabled(request.data)
        response.success = True
        state = "enabled" if request.data else "disabled (delta_hat held, no dither)"
        response.message = f"adaptation {state}; delta_hat = {float(self.seeker.delta_hat[0]):.6g}"
        self.get_logger().info(response.message)
        return response

    def on_reset(self, request, response):
        self.seeker.reset()
        if self.state_file:
            self.save_state()
        response.success = True
        response.message = f"reset: delta_hat = {float(self.seeker.delta_hat[0]):.6g}"
        self.get_logger().info(response.message)
        return response


def main(args=None):
    main_for(ExtremumSeekerNode, args)


if __name__ == "__main__":
    main()
