"""``deadzone-es run``: the three-node ROS 2 graph (lockstep or real time), summarised.

Starts the nodes from their console scripts (see :mod:`deadzone_es_ros.orchestration`),
shows progress on stderr, and prints the same JSON summary keys as ``simulate`` (computed
by :func:`~deadzone_es_ros.summary.summarize_series` on what the observer received) plus
``mode`` and ``topics`` ({topic: {count, rate_hz}}).
"""


from __future__ import annotations

HELP = "run the three-node ROS 2 graph (lockstep or real time) and summarise it"

import json
import os
import sys
import time

from ..errors import CliError
from ...core.config import build_config
from ._common import add_experiment_arguments, overrides_from_args, raw_parameters, write_json


def add_arguments(parser) -> None:
    add_experiment_arguments(parser)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep: as fast as the graph goes, bit-identical to simulate (default); "
                             "realtime: the plant steps on a wall-clock timer")
    parser.add_argument("--record", metavar="BAG", help="also record every topic into this bag (recorder node)")
    parser.add_argument("--out", metavar="DIR", help="write run.png and summary.json into DIR")
    parser.add_argument("--log-dir", metavar="DIR", help="node logs here (default: a temporary directory)")


def _progress(graph) -> None:
    obs = graph.observer
    dh, cost = obs.latest("delta_hat"), obs.latest("cost")
    fmt = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
    print(f"  t = {graph.sim_time():8.2f} s   delta_hat = {fmt(dh)}   J = {fmt(cost)}", file=sys.stderr,
          flush=True)


def topic_rates(observed, mode: str) -> dict:
    """{topic: {count, rate_hz}} as received: rate in simulated time (the observer's /clock at
    each receipt) in lockstep, in wall time in real time."""
    out = {}
    for topic, count in sorted(observed.counts.items()):
        rate = observed.rate_hz(topic, sim_time=(mode == "lockstep"))
        out[topic] = {"count": int(count), "rate_hz": None if rate is None else round(float(rate), 3)}
    return out


def main(args) -> int:
    from ...ros.orchestration.graph import Graph, GraphError
    from ...core.summary import run_summary

    params = raw_parameters(args)
    config = build_config(params)                    # one clear line before any process starts
    overrides = overrides_from_args(args)
    metadata = {"config_files": args.config, "overrides": overrides}
    print(f"deadzone-es run: {args.mode} graph, {config.plant.model} model, t_end = {config.t_end:g} s", file=sys.stderr)
    started = time.monotonic()
    try:
        graph = Graph(args.config, overrides, mode=args.mode, record_bag=args.record, log_dir=args.log_dir,
                      run_metadata=metadata)
        graph.start()
    except GraphError as exc:
        raise CliError(str(exc)) from None
    reason = "done"
    try:
        reason = graph.run(progress=_progress)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        _progress(graph)                 # the final state, also for runs shorter than one interval
        result = graph.stop()
    wall = time.monotonic() - started
    seen = result.observed
    theta, delta_hat, cost = seen.series("theta"), seen.series("delta_hat"), seen.series("cost")
    steps = min(len(theta), len(delta_hat), len(cost), len(seen.series("gradient")))
    if steps == 0:
        raise CliError(f"no complete step observed ({reason})\n{graph.log_tails()}")
    stopped = None
    if result.exit_codes.get("plant") == 3:
        stopped = "tilt limit exceeded (plant exit status 3)"
    elif reason not in ("done",):
        stopped = reason
    failed = {n: c for n, c in result.exit_codes.items() if c not in (0, None) and not (n == "plant" and c == 3)}
    summary = run_summary(seen.values, config, seen.wall_time_s("/theta"), stopped, mode=args.mode,
                          topics=topic_rates(seen, args.mode), exit_codes=result.exit_codes,
                          log_dir=graph.log_dir, total_wall_time_s=round(wall, 3))
    if args.record:
        summary["bag"] = args.record
    if args.out:
        from ...io.plotting import plot_run
        import numpy as np
        os.makedirs(args.out, exist_ok=True)
        start = config.seeker.start_step * config.sample_time if config.seeker.start_step >= 0 else None
        gradient = seen.series("gradient")[:steps]
        summary["png"] = plot_run(np.arange(steps) * config.sample_time, delta_hat[:steps], theta[:steps],
                                  cost[:steps], gradient, os.path.join(args.out, "run.png"),
                                  title=f"{config.plant.model} model ({args.mode} graph), true δ = "
                                        f"{config.plant.true_dead_zone:g}, K = {config.seeker.gain:g}",
                                  true_dead_zone=config.plant.true_dead_zone, es_start_s=start)
        write_json(os.path.join(args.out, "summary.json"), summary)
    write_json(args.json, summary)
    print(json.dumps(summary, indent=2, sort_keys=True))
    if failed:
        for name in failed:
            print(f"deadzone-es run: {name} exited {failed[name]}; log: {os.path.join(graph.log_dir, name + '.log')}",
                  file=sys.stderr)
        return 1
    return 1 if stopped else 0
