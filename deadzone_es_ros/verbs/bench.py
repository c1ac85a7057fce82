"""``deadzone-es bench offline|graph``: simulator throughput, node-graph timing (one run each)."""

from __future__ import annotations

import importlib

BENCHMARKS = {
    "offline": "offline simulator throughput (single and batched runs)",
    "graph": "3-node graph: lockstep steps/s, ping-pong RTT floor, real-time jitter and latency",
}


def _module(name: str):
    return importlib.import_module(f"deadzone_es_ros.benchmarks.{name}")


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    sub.required = True
    for name, help_text in BENCHMARKS.items():
        bench = sub.add_parser(name, help=help_text, description=help_text)
        try:
            module = _module(name)       # benchmark modules import rclpy/simulate only in main()
        except ModuleNotFoundError as exc:
            if exc.name != f"deadzone_es_ros.benchmarks.{name}":
                raise
            module = None
        else:
            module.add_arguments(bench)
        bench.set_defaults(_benchmark=name, _bench_module=module)


def main(args) -> int:
    from ..cli import CliError

    if args._bench_module is None:
        raise CliError(f"benchmark '{args._benchmark}' is not installed in this checkout")
    return int(args._bench_module.main(args) or 0)
