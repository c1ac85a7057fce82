"""``deadzone-es check-driver``: check a running plant driver (your robot) against the driver contract.

Connects to whatever node publishes /measurement and /theta and subscribes /u (``--namespace``),
then acts as the controller for a few seconds and prints one row per part of the contract
(:mod:`deadzone_es_ros.core.driver_check`): the measurement layout against the design model, θ,
the rate and period jitter, the stamp clock, whether the applied input follows commanded steps,
and what the driver does when u stops (watchdog). Exit 0 only if every row passes, 1 otherwise,
2 for bad input or when another node publishes /u already (two commanders: the check refuses).

It PUBLISHES /u itself: it balances the robot with the LQG of the design model (no dead-zone
compensation, δ̂ = 0, as the thesis starts), adds a ±``--step`` A square wave (10 periods a
level) for the step row, sends ``--step`` A once and then nothing for ``--silence`` s for the
watchdog row. Hold a real robot or put it on a stand: after the last row its motor is off.
"""

from __future__ import annotations

import sys
import time

from ..errors import CliError
from ._common import add_namespace_argument, check_number, check_output, write_json

HELP = "check a running plant driver (robot) against the driver contract; publishes u itself"

#: The step row: how long the square wave runs [s] (at least STEP_MIN_PERIODS periods) and its half period.
STEP_S, STEP_MIN_PERIODS, STEP_HALF_PERIOD = 1.0, 60, 10
#: Between the step row and the watchdog row the LQG alone brings the robot back [s].
RECOVER_S = 0.5
#: Discovery: once the driver is seen, this long more for another /u publisher to show up [s].
SETTLE_S = 1.0


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="parameter file(s) of the robot: the design model (controller.design_model, "
                             "plant.model) and sample_time; repeat to overlay (default: the thesis's)")
    add_namespace_argument(parser, "the driver's topics resolve into it; default /")
    parser.add_argument("--measure", type=float, default=3.0, metavar="S",
                        help="seconds of balancing measured for layout, rate, jitter and stamps (default 3)")
    parser.add_argument("--step", type=float, default=3.0, metavar="A",
                        help="amplitude of the square wave added to u, and the last u before the silence "
                             "(default 3 A, beyond the thesis robot's 2 A dead-zone)")
    parser.add_argument("--silence", type=float, default=1.0, metavar="S",
                        help="seconds without u for the watchdog row; longer than the driver's command timeout "
                             "(default 1 s)")
    parser.add_argument("--off-tolerance", type=float, default=0.05, metavar="A",
                        help="|u_applied| at most this counts as motor off (default 0.05 A)")
    parser.add_argument("--wait", type=float, default=30.0, metavar="S",
                        help="how long to wait for the driver's topics and its first measurement (default 30 s)")
    parser.add_argument("--json", metavar="FILE", help="also write the rows as JSON here")


class _Recording:
    """What the measurement callback records and the phase it is in."""

    def __init__(self, outputs: int, sample_time: float, measure_s: float):
        self.outputs = outputs
        self.phase = "balance"
        self.ends = {"balance": measure_s, "step": max(STEP_S, STEP_MIN_PERIODS * sample_time)}
        self.phase_start = None            # monotonic s when the phase began
        self.names, self.positions, self.stamps, self.received, self.monotonic, self.arrivals = [], [], [], [], [], []
        self.thetas = []
        self.step_sent, self.step_applied = [], []
        self.silence_times, self.silence_applied = [], []
        self.u_last = 0.0
        self.last_u_s = None
        self.published = 0


def _applied(positions, outputs: int):
    return positions[outputs] if len(positions) > outputs else None


def _run_check(args, config, namespace: str) -> tuple[list, dict]:
    import math

    import numpy as np

    from ...core import driver_check as dc
    from ...core.loop import build_controller, design_model
    from ...core.topology import BY_NAME, resolve
    from .monitor import ensure_localhost_discovery

    ensure_localhost_discovery()
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from dataclasses import replace

    from ...ros.executor import make_executor
    from ...ros.qos import qos_profile, topic_qos

    names = {t: resolve(t, namespace) for t in ("/measurement", "/theta", "/u")}
    output_names = design_model(config).output_names
    outputs = len(output_names)
    ts = config.sample_time
    controller = build_controller(config)
    delta = np.zeros(1)                                      # no compensation: D̂_0 is the identity
    rec = _Recording(outputs, ts, args.measure)
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("check_driver", context=context, start_parameter_services=False)
    executor = make_executor(context)          # the nodes' own (lean) executor: the answers are timely
    executor.add_node(node)
    info: dict = {"namespace": namespace, "topics": names}
    try:
        def spin_until(condition, timeout_s):
            deadline = time.monotonic() + timeout_s
            while not condition() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            return condition()

        def nodes_of(infos):
            return sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)

        found = lambda: (node.count_publishers(names["/measurement"]) and node.count_publishers(names["/theta"])  # noqa: E731
                         and node.count_subscribers(names["/u"]))
        best_effort = lambda t: qos_profile(replace(BY_NAME[t].qos, reliability="best_effort"))  # noqa: E731
        pub_u = None

        def on_theta(msg):
            if pub_u is not None and rec.phase != "silence":
                rec.thetas.append(msg.data)

        def on_measurement(msg, message_info):
            if pub_u is None:                                 # not commanding (yet): nothing to judge
                return
            now = time.monotonic()
            positions = tuple(msg.position)
            applied = _applied(positions, outputs)
            if rec.phase == "silence":
                rec.silence_times.append(now)
                rec.silence_applied.append(applied if applied is not None else math.nan)
                return
            received = message_info.get("received_timestamp") if message_info else None
            rec.names.append(tuple(msg.name))
            rec.positions.append(positions)
            rec.stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            rec.received.append(received or time.time_ns())
            rec.monotonic.append(time.monotonic_ns())
            rec.arrivals.append(now)
            if rec.phase_start is None:
                rec.phase_start = now
            if rec.phase == "step":
                rec.step_sent.append(rec.u_last)
                rec.step_applied.append(applied if applied is not None else math.nan)
            if len(positions) >= outputs and all(math.isfinite(v) for v in positions):
                y = np.array([positions[:outputs]])
                controller.update(y, np.array([rec.u_last]), np.array([applied if applied is not None else rec.u_last]))
            u = float(controller.command(delta)[0])
            elapsed = now - rec.phase_start
            if rec.phase == "balance" and elapsed >= rec.ends["balance"]:
                rec.phase, rec.phase_start, elapsed = "step", now, 0.0
            elif rec.phase == "step" and elapsed >= rec.ends["step"]:
                rec.phase, rec.phase_start, elapsed = "recover", now, 0.0
            if rec.phase == "step":
                u += args.step if (len(rec.step_sent) // STEP_HALF_PERIOD) % 2 == 0 else -args.step
            if rec.phase == "recover" and elapsed >= RECOVER_S:
                u = args.step                                 # the last u: then silence
                rec.phase = "silence"
                rec.last_u_s = time.monotonic()
            rec.u_last = u
            pub_u.publish(Float64(data=u))
            rec.published += 1

        node.create_subscription(JointState, names["/measurement"], on_measurement, best_effort("/measurement"))
        node.create_subscription(Float64, names["/theta"], on_theta, best_effort("/theta"))
        if not spin_until(found, args.wait):
            missing = [f"{names['/measurement']} has {node.count_publishers(names['/measurement'])} publishers",
                       f"{names['/theta']} has {node.count_publishers(names['/theta'])} publishers",
                       f"{names['/u']} has {node.count_subscribers(names['/u'])} subscribers"]
            return [dc.Row("driver found", False, "; ".join(missing),
                           "a node publishing /measurement and /theta, subscribing /u")], info
        spin_until(lambda: False, SETTLE_S)                      # another commander would show up now
        others = nodes_of(node.get_publishers_info_by_topic(names["/u"]))
        if others:
            raise CliError(f"refusing to run: {names['/u']} already has a publisher ({', '.join(others)}); "
                           "check-driver publishes u itself: stop that node first")
        driver = nodes_of(node.get_publishers_info_by_topic(names["/measurement"]))
        info["driver_nodes"] = driver
        rows = [dc.Row("driver found", True, f"{', '.join(driver)} publishes {names['/measurement']}, "
                       f"{names['/theta']} and subscribes {names['/u']}",
                       "a node publishing /measurement and /theta, subscribing /u")]
        print(f"check-driver: found {', '.join(driver)}; now PUBLISHING {names['/u']} (LQG of the "
              f"{config.controller.design_model} model, no compensation; ±{args.step:g} A steps; then "
              f"{args.silence:g} s without u): hold the robot", file=sys.stderr, flush=True)
        pub_u = node.create_publisher(Float64, names["/u"], topic_qos("/u"))
        if not spin_until(lambda: rec.arrivals, args.wait):
            rows.append(dc.Row("measurements", False, f"none within {args.wait:g} s of publishing u",
                               "the driver steps at 1/Ts once it has a commander"))
            return rows, info
        total = args.measure + rec.ends["step"] + RECOVER_S + args.wait
        if not spin_until(lambda: rec.phase == "silence", total):
            peak = max((abs(v) for v in rec.thetas if math.isfinite(v)), default=math.nan)
            rows.append(dc.Row("measurements", False, f"stopped after {len(rec.arrivals)}, in the {rec.phase} phase "
                               f"(|θ| up to {peak:.3g} rad: did the robot fall?)", "the driver steps at 1/Ts throughout"))
        else:
            spin_until(lambda: time.monotonic() - rec.last_u_s >= args.silence, args.silence + 1.0)
        info["u_published"] = rec.published
        layout = dc.check_layout(rec.names, rec.positions, output_names)
        rows += [layout, dc.check_theta(rec.thetas, len(rec.names)), dc.check_rate(rec.arrivals, ts),
                 dc.check_jitter(rec.arrivals, [t / 1e9 for t in rec.stamps], ts),
                 dc.check_stamps(rec.stamps, rec.received, rec.monotonic)]
        has_applied = bool(rec.positions) and all(len(p) > outputs for p in rec.positions)
        if not has_applied:
            why = f"no u_applied (position {outputs}) in /measurement"
            rows += [dc.not_run("input step", "u_applied follows the steps", why),
                     dc.not_run("watchdog", "u_applied → 0 after u stops", why)]
        else:
            rows.append(dc.check_step(rec.step_sent, rec.step_applied, args.step))
            rows.append(dc.check_watchdog(rec.last_u_s, rec.silence_times, rec.silence_applied, args.silence,
                                          args.off_tolerance) if rec.last_u_s is not None else
                        dc.not_run("watchdog", "u_applied → 0 after u stops", "the check did not get that far"))
        return rows, info
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main(args) -> int:
    from ...core.driver_check import format_table
    from ...core.topology import normalize_namespace
    from ...io.parameter_files import load_config

    for flag, value, exclusive in (("--measure", args.measure, True), ("--step", args.step, True),
                                   ("--silence", args.silence, True), ("--off-tolerance", args.off_tolerance, False),
                                   ("--wait", args.wait, True)):
        check_number(value, flag, 0.0, exclusive=exclusive)
    config = load_config(args.config)
    check_output(args.json, "--json")
    namespace = normalize_namespace(args.namespace or "/")
    rows, info = _run_check(args, config, namespace)
    print(f"check-driver: {', '.join(info.get('driver_nodes', [])) or 'no driver'} in namespace {namespace}, "
          f"design model {config.controller.design_model}, Ts = {config.sample_time:g} s; check-driver published "
          f"{info.get('u_published', 0)} u itself (LQG, ±{args.step:g} A steps, then {args.silence:g} s silence)")
    print(format_table(rows))
    passed = sum(r.passed is True for r in rows)
    print(f"check-driver: {passed} of {len(rows)} rows pass", file=sys.stderr)
    write_json(args.json, {"namespace": namespace, **info, "passed": passed == len(rows),
                           "rows": [{"row": r.name, "verdict": r.verdict, "measured": r.measured,
                                     "expected": r.expected} for r in rows]})
    return 0 if passed == len(rows) else 1
