"""``deadzone-es simulate``: the closed loop offline, with series, PNG and JSON summary."""

from __future__ import annotations

import json
import os

import numpy as np

from ..summary import summarize_series
from ._common import add_experiment_arguments, experiment_from_args, write_json


def add_arguments(parser) -> None:
    add_experiment_arguments(parser)
    parser.add_argument("--out", metavar="DIR", help="write series.csv and run.png into DIR")


def run_summary(result) -> dict:
    cfg = result.config
    summary = summarize_series(result["theta"], result["delta_hat"], result["cost"], cfg.sample_time,
                               cfg.seeker.cost_window, cfg.seeker.start_step, result.wall_time_s)
    summary.update(model=cfg.model, stopped_reason=result.stopped_reason)
    return summary


def write_series(path: str, result) -> None:
    names = ("theta", "u", "u_applied", "delta", "delta_hat", "cost", "gradient")
    table = np.column_stack([result.time] + [result[name] for name in names])
    np.savetxt(path, table, delimiter=",", header="time," + ",".join(names), comments="", fmt="%.17g")


def main(args) -> int:
    from ..plotting import plot_run        # imported here: `deadzone-es --help` stays fast
    from ..simulation import simulate

    config = experiment_from_args(args)
    result = simulate(config)
    summary = run_summary(result)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        write_series(os.path.join(args.out, "series.csv"), result)
        start = config.seeker.start_step * config.sample_time if config.seeker.start_step >= 0 else None
        png = plot_run(result.time, result["delta_hat"], result["theta"], result["cost"], result["gradient"],
                       os.path.join(args.out, "run.png"),
                       title=f"{config.model} model, true δ = {config.true_dead_zone:g}, K = {config.seeker.gain:g}",
                       true_dead_zone=config.true_dead_zone, es_start_s=start)
        summary["png"] = png
        summary["series"] = os.path.join(args.out, "series.csv")
        write_json(os.path.join(args.out, "summary.json"), summary)
    write_json(args.json, summary)
    print(json.dumps(summary, indent=2, sort_keys=True))
    if result.stopped_reason:
        print(f"stopped: {result.stopped_reason}")
        return 1
    return 0
