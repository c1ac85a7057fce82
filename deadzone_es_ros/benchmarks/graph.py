"""``deadzone-es bench graph``: timing of the node graph, every figure measured in this one run.

1. Lockstep: steps/s and × real time of the 3-node graph (observer receive times of /theta).
2. Floor: rclpy ping-pong round trip between two processes (Float64, the graph's QoS), median
   and p99: both processes on the nodes' LeanExecutor (the floor the graph runs against), then
   the echo process on SingleThreadedExecutor and, if present, rclpy's EventsExecutor; the
   ratio lockstep step time / lean ping-pong RTT (a step is 3 hops in series).
3. Real time (~20 s): /theta period jitter |Δt − Ts| p50/p99 at the observer, control latency
   (measurement published → u received by the plant) p50/p99 and late controls, as the
   plant reports them at exit.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--lockstep-t-end", type=float, default=60.0, metavar="S",
                        help="simulated seconds of the lockstep run (default 60)")
    parser.add_argument("--realtime-seconds", type=float, default=20.0, metavar="S",
                        help="wall seconds of the real-time run (default 20)")
    parser.add_argument("--pings", type=int, default=2000, help="ping-pong round trips per executor")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def _pct(values, q) -> float | None:
    from ..core.summary import percentiles

    return percentiles(values, (q,))[f"p{q}"]


# -- ping-pong -----------------------------------------------------------------------------------
def echo_main(executor_kind: str) -> int:
    """Child process: echo /bench_ping to /bench_pong until SIGINT/SIGTERM."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from std_msgs.msg import Float64

    from ..ros.qos import qos_profile
    from ..core.topology import DATA_QOS as _DATA
    DATA_QOS = qos_profile(_DATA)

    rclpy.init()
    node = rclpy.create_node("bench_echo", start_parameter_services=False)
    pub = node.create_publisher(Float64, "/bench_pong", DATA_QOS)
    node.create_subscription(Float64, "/bench_ping", pub.publish, DATA_QOS)
    if executor_kind == "events":
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    elif executor_kind == "lean":
        from ..ros.executor import LeanExecutor
        executor = LeanExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def ping_pong(executor_kind: str, pings: int, env: dict, timeout_s: float = 60.0) -> dict:
    """Round trips from this process through an echo process; both on the graph nodes'
    LeanExecutor for ``lean``, else this side on SingleThreadedExecutor."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from ..ros.qos import qos_profile
    from ..core.topology import DATA_QOS as _DATA
    DATA_QOS = qos_profile(_DATA)

    child = subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.benchmarks.graph", "--echo", executor_kind],
                             env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]), signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("bench_ping", context=context, start_parameter_services=False)
    got = []
    node.create_subscription(Float64, "/bench_pong", lambda m: got.append(m.data), DATA_QOS)
    pub = node.create_publisher(Float64, "/bench_ping", DATA_QOS)
    if executor_kind == "lean":
        from ..ros.executor import LeanExecutor
        executor = LeanExecutor(context=context)
    else:
        executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    rtts = []
    status = "ok"
    try:
        deadline = time.monotonic() + 20
        while (pub.get_subscription_count() < 1 or not got) and time.monotonic() < deadline:
            pub.publish(Float64(data=-1.0))          # warm-up until the echo answers
            executor.spin_once(timeout_sec=0.1)
        if not got:
            status = "echo never answered"
        stop_at = time.monotonic() + timeout_s
        for i in range(pings if status == "ok" else 0):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(Float64(data=float(i)))
            while float(i) not in got:
                executor.spin_once(timeout_sec=0.5)
                if time.monotonic() > stop_at:
                    status = f"stalled after {i} round trips"
                    break
            if status != "ok":
                break
            rtts.append(time.perf_counter() - t0)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        os.killpg(child.pid, signal.SIGINT)
        try:
            child.wait(timeout=3)
            exit_note = f"exit {child.returncode} on SIGINT"
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
            exit_note = "ignored SIGINT for 3 s (SIGKILL)"
    return {"executor": executor_kind, "status": status, "round_trips": len(rtts),
            "rtt_median_us": None if not rtts else _pct(rtts, 50) * 1e6,
            "rtt_p99_us": None if not rtts else _pct(rtts, 99) * 1e6, "echo_process": exit_note}


# -- graph runs ----------------------------------------------------------------------------------
def lockstep_run(configs, t_end: float) -> dict:
    from ..ros.orchestration.graph import Graph

    with Graph(configs, {"simulation.t_end": t_end}, mode="lockstep") as graph:
        reason = graph.run(timeout=max(120.0, 10 * t_end))
        result = graph.stop()
    times = result.observed.receive_times["/theta"]
    steps = len(times)
    span = float(times[-1] - times[0]) if steps > 1 else float("nan")
    per_s = (steps - 1) / span
    return {"steps": steps, "reason": reason, "wall_s": span, "steps_per_s": per_s,
            "x_real_time": per_s * graph.sample_time, "step_time_us": 1e6 / per_s,
            "exit_codes": result.exit_codes}


def realtime_run(configs, seconds: float) -> dict:
    from ..ros.orchestration.graph import Graph

    with Graph(configs, {"simulation.t_end": 10 * seconds + 100}, mode="realtime") as graph:
        reason = graph.run(wall_duration=seconds)
        result = graph.stop()
    ts = graph.sample_time
    periods = np.diff(result.observed.receive_times["/theta"])
    jitter = np.abs(periods - ts)
    plant = result.reports.get("plant", {})
    latency = plant.get("control_latency_us", {})
    return {"reason": reason, "theta_messages": int(result.observed.counts["/theta"]),
            "theta_rate_hz": result.observed.rate_hz("/theta"),
            "theta_period_jitter_us": {"p50": _pct(jitter, 50) * 1e6, "p99": _pct(jitter, 99) * 1e6},
            "control_latency_us": latency, "late_controls": plant.get("late_controls"),
            "plant_steps": plant.get("ticks"), "exit_codes": result.exit_codes}


def main(args) -> int:
    from ..io.parameter_files import default_config_path
    from ..ros.orchestration.graph import default_domain_id

    configs = args.config or [default_config_path()]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(default_domain_id()))
    started = time.monotonic()
    figures: dict = {"domain_id": int(env["ROS_DOMAIN_ID"]), "cpus": os.cpu_count(),
                     "load_average_at_start": os.getloadavg()[0]}
    print("bench graph: lockstep run ...", file=sys.stderr, flush=True)
    figures["lockstep"] = lockstep_run(configs, args.lockstep_t_end)
    figures["ping_pong"] = []
    try:
        import rclpy.experimental  # noqa: F401
        kinds = ["lean", "single", "events"]
    except ImportError:
        kinds = ["lean", "single"]
    figures["events_executor_available"] = "events" in kinds
    for kind in kinds:
        print(f"bench graph: ping-pong, echo on {kind} executor ...", file=sys.stderr, flush=True)
        figures["ping_pong"].append(ping_pong(kind, args.pings, env))
    floor = figures["ping_pong"][0]["rtt_median_us"]
    figures["step_time_over_rtt"] = None if not floor else figures["lockstep"]["step_time_us"] / floor
    print("bench graph: real-time run ...", file=sys.stderr, flush=True)
    figures["realtime"] = realtime_run(configs, args.realtime_seconds)
    figures["bench_wall_s"] = time.monotonic() - started
    _print(figures)
    if args.json:
        from ..cli.verbs._common import write_json
        write_json(args.json, figures)
    return 0


def _fmt(value, unit="", digits=1):
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def _print(f: dict) -> None:
    ls, rt = f["lockstep"], f["realtime"]
    print(f"lockstep 3-node graph : {ls['steps']} steps in {ls['wall_s']:.2f} s = {ls['steps_per_s']:.0f} steps/s "
          f"= {ls['x_real_time']:.2f} x real time ({ls['step_time_us']:.0f} us/step)")
    for pp in f["ping_pong"]:
        print(f"ping-pong RTT (echo {pp['executor']:6s}): median {_fmt(pp['rtt_median_us'], ' us')}, "
              f"p99 {_fmt(pp['rtt_p99_us'], ' us')} over {pp['round_trips']} round trips [{pp['status']}; "
              f"echo {pp['echo_process']}]")
    print(f"lockstep step / RTT   : {_fmt(f['step_time_over_rtt'], '', 2)}")
    print(f"real time ({rt['theta_messages']} θ msgs): /theta {_fmt(rt['theta_rate_hz'], ' Hz', 2)}, period jitter "
          f"p50 {_fmt(rt['theta_period_jitter_us']['p50'], ' us')}, p99 {_fmt(rt['theta_period_jitter_us']['p99'], ' us')}")
    lat = rt["control_latency_us"] or {}
    print(f"control latency       : p50 {_fmt(lat.get('p50'), ' us')}, p99 {_fmt(lat.get('p99'), ' us')}; "
          f"late controls {rt['late_controls']} of {rt['plant_steps']} steps")
    print(f"({f['cpus']} cpus, load average {f['load_average_at_start']:.2f} at start; "
          f"bench took {f['bench_wall_s']:.0f} s)")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--echo":
        sys.exit(echo_main(sys.argv[2]))
    sys.exit("usage: python -m deadzone_es_ros.benchmarks.graph --echo single|events")
