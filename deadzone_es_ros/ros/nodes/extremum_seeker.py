"""``extremum_seeker`` node: wires the seeker runtime (:mod:`...core.seeker_runtime`) to its topics.

The extremum seeker is the core :class:`ExtremumSeeker` (§3.1). On each θ(k) it publishes every
series topic the topology table gives it, in the table's order: /delta = δ(k+1) first (the
controller waits for it), then /delta_hat δ̂(k+1), /cost J(k), /gradient ξ(k) (eqs 3.3–3.15).
δ(0) goes out once its publishers are matched (both modes). Real time: θ silent for
``stale_periods``·Ts of wall time freezes adaptation until N fresh samples have refilled the
cost window (the runtime's :meth:`~...core.seeker_runtime.SeekerRuntime.check_stale`).
Services ``~/enable`` (SetBool) and ``~/reset`` (Trigger).
"""

from __future__ import annotations

import sys

from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from ...core.loop import build_seeker
from ...core.seeker_runtime import SEEKER_NODE, SEEKER_PACINGS
from ...io.state_file import StateFileError, read_delta_hat, write_delta_hat
from ...core.topology import BY_NAME, published_by, readers
from ..guards import InputGate, NanGuard, SequenceCheck
from ..intra_process import IntraProcessBus, create_publisher, create_subscription
from ..lifecycle import lockstep_peers, main_for, runtime_log, start_answer_collector, wait_until_matched
from ..parameters import declare_node_parameters
from ..qos import topic_qos

_THETA = BY_NAME["/theta"]
#: What the seeker publishes on each θ, in this order: δ(k+1) first (the controller waits for it).
_OUTPUTS = published_by(SEEKER_NODE)


class ExtremumSeekerNode(Node):
    NODE_NAME = SEEKER_NODE

    def __init__(self, intra_process: IntraProcessBus | None = None):
        super().__init__(self.NODE_NAME)
        self.config = config = declare_node_parameters(self, "extremum_seeker")
        self.mode = config.mode
        if intra_process is not None:        # composed (graph_container --use-intra-process-comms)
            intra_process.join(self, self.mode)
        pacing = SEEKER_PACINGS[self.mode]
        self.runtime = pacing(config, build_seeker(config), runtime_log(self))
        self.seeker = self.runtime.seeker
        self.state_file = config.parameters["extremum_seeker.state_file"]
        self._state_error = False
        if self.state_file:
            kept = read_delta_hat(self.state_file)        # a damaged file: one line, exit 2
            if kept is not None:
                self.seeker.resume(kept)
                self.get_logger().info(f"resumed delta_hat = {float(self.seeker.delta_hat[0]):.6g} from "
                                       f"'{self.state_file}' (~/reset returns to delta_hat(0))")
        # publications made, per topic, counted as each publish() returns (see the plant)
        self.published = {topic.name: 0 for topic in _OUTPUTS}
        self.collector = None          # real time, realtime.gc freeze: GC after answers
        if not pacing.lockstep:        # before any publisher is seen (see the controller)
            self.collector = start_answer_collector(self)
        self.outputs = {topic.series: create_publisher(self, intra_process, Float64, topic, topic_qos(topic.name))
                        for topic in _OUTPUTS}
        self.seq_theta = SequenceCheck(self, _THETA.name)
        self.guard_theta = NanGuard(self, _THETA.name, "skipping the sample and holding delta_hat",
                                    valid=self.seeker.accepts)
        self.gate_theta = InputGate(self, _THETA.name, pacing.lockstep, "delta_hat is held")
        self.gate_theta.subscription = create_subscription(self, intra_process, Float64, _THETA, self.on_theta,
                                                           topic_qos(_THETA.name))
        self.create_service(SetBool, "~/enable", self.on_enable)
        self.create_service(Trigger, "~/reset", self.on_reset)

    @property
    def ready(self) -> bool:
        return self.runtime.ready

    @ready.setter
    def ready(self, value: bool) -> None:
        self.runtime.ready = value

    def start(self, executor):
        params = self.config.parameters
        peers = (lockstep_peers(self, [(self.outputs[t.series], t.subscribers) for t in _OUTPUTS])
                 if self.runtime.lockstep else None)
        wait_until_matched(self, executor, [(self.outputs[topic.series], readers(topic, observers=params["observers"]))
                                            for topic in _OUTPUTS], params["match_timeout"], peers=peers)
        self.ready = True
        self.outputs["delta"].publish(Float64(data=float(self.seeker.delta[0])))     # δ(0)
        self.published[BY_NAME["/delta"].name] += 1
        if self.state_file:
            self.save_state()
            self.create_timer(1.0, self.save_state, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        if not self.runtime.lockstep:
            steady = RclClock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(min(self.config.seeker.stale_after_s / 2, 0.5), self.runtime.check_stale, clock=steady)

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
        self.runtime.check_stale()

    def on_theta(self, msg: Float64, info):       # two required arguments: rclpy passes MessageInfo
        if not self.gate_theta.admit(info, msg.data):
            return
        self.seq_theta(info)
        runtime = self.runtime
        if not runtime.listening():          # lockstep: not before δ(0) is out; real time: whatever arrives
            return
        if info and runtime.measures_jitter:
            self._theta_received(info)
        values = runtime.theta(msg.data if self.guard_theta.accept(msg.data) else None)
        outputs, published = self.outputs, self.published
        for topic in _OUTPUTS:
            outputs[topic.series].publish(Float64(data=values[topic.series]))
            published[topic.name] += 1
        if self.collector is not None:
            self.collector.answered()

    def _theta_received(self, info) -> None:
        """One θ's reception stamps, for the runtime's /theta period jitter (real time)."""
        self.runtime.received(info.get("received_timestamp"), info.get("publication_sequence_number"),
                              info.get("source_timestamp"))

    def report(self) -> dict:
        """What the seeker published per topic (δ(0) once more on /delta) and refused; real time:
        the /theta period jitter as its reader received the samples."""
        return {"mode": self.mode, "published": dict(self.published), "rejected_theta": self.guard_theta.rejected,
                "refused_theta": self.gate_theta.refused, **self.runtime.report()}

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
