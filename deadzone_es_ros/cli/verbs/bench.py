"""``deadzone-es bench offline|graph|es|profile|restart|controller-kill|recorder-stop``: simulator
throughput, node-graph timing, estimator convergence, where lockstep CPU goes, restart times,
whether a controller crash tips the robot, how fast a recorder stops."""

from __future__ import annotations

from ...benchmarks import controller_kill, es, graph, offline, profile, recorder_stop, restart

HELP = "benchmarks: 'offline' simulator throughput, 'graph' node-graph timing, 'es' estimator convergence"

#: benchmark name -> (module, help); each module imports rclpy or the simulator only in main().
BENCHMARKS = {
    "offline": (offline, "offline simulator throughput (single and batched runs)"),
    "es": (es, "convergence time of every gradient estimator x model x delta_hat(0)"),
    "graph": (graph, "3-node graph: lockstep steps/s, ping-pong RTT floor, real-time jitter and latency"),
    "profile": (profile, "where the CPU of a lockstep run goes, per process (py-spy)"),
    "restart": (restart, "how long a SIGKILLed plant, controller or seeker takes to rejoin the real-time loop"),
    "recorder-stop": (recorder_stop, "how long a standalone recorder takes to stop on SIGINT while a real-time "
                                     "graph runs, and what its bag holds"),
    "controller-kill": (controller_kill, "SIGKILL the real-time controller and restart it at once, --runs times: "
                                         "the gap, peak |theta|, whether the robot reached the tilt limit"),
}


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    sub.required = True
    for name, (module, help_text) in BENCHMARKS.items():
        bench = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(bench)
        bench.set_defaults(_bench_module=module)


def main(args) -> int:
    return int(args._bench_module.main(args) or 0)
