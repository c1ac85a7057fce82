"""``deadzone-es simulate``: the closed loop offline, with series, PNG and JSON summary."""

from __future__ import annotations

import json
import os

import numpy as np

from ...core.summary import run_summary
from ...core.topology import RUN_SERIES
from ...io.atomic_file import replaced_atomically
from ..errors import CliError
from ._common import add_experiment_arguments, check_output, experiment_from_args, write_json

HELP = "run the closed loop offline (no ROS) and write series, PNG and JSON summary"


def add_arguments(parser) -> None:
    add_experiment_arguments(parser)
    parser.add_argument("--out", metavar="DIR", help="write series.csv and run.png into DIR")


def write_series(path: str, result) -> None:
    """``series.csv``: a header ``t,theta,u,delta,delta_hat,cost,gradient`` (the loop's series of
    the topology table) and one row per step."""
    table = np.column_stack([result.time] + [result[name] for name in RUN_SERIES])
    with replaced_atomically(path) as tmp:
        np.savetxt(tmp, table, delimiter=",", header="t," + ",".join(RUN_SERIES), comments="", fmt="%.17g")


def write_identification_data(path: str, result) -> None:
    """``identification.csv``: ``t,excitation,u_applied,y1..yp`` — what /excitation and
    /measurement carry, the input of ``deadzone-es identify`` for an offline run."""
    outputs = np.asarray(result["y"]).reshape(result.steps, -1)
    names = ["t", "excitation", "u_applied"] + [f"y{j + 1}" for j in range(outputs.shape[1])]
    table = np.column_stack([result.time, result["excitation"], result["u_applied"], outputs])
    with replaced_atomically(path) as tmp:
        np.savetxt(tmp, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")


def main(args) -> int:
    from ...core.simulation import simulate     # imported here: `deadzone-es --help` stays fast

    config = experiment_from_args(args)
    check_output(args.json, "--json")
    check_output(args.out, "--out", directory=True)
    result = simulate(config)
    summary = run_summary(result.signals, config, result.wall_time_s, result.stopped_reason)
    if args.out:
        summary["png"] = os.path.join(args.out, "run.png")
        summary["series"] = os.path.join(args.out, "series.csv")
    print(json.dumps(summary, indent=2, sort_keys=True), flush=True)     # the result first: then files
    write_json(args.json, summary)                                       # the small one before --out's
    if args.out:
        try:
            _write_outputs(args.out, config, result, summary)
        except OSError as exc:
            raise CliError(f"cannot write into --out '{args.out}': {exc.strerror or exc}") from None
    if result.stopped_reason:
        print(f"stopped: {result.stopped_reason}")
        return 1
    return 0


def _write_outputs(out: str, config, result, summary) -> None:
    from ...io.plotting import extra_panels, plot_run

    write_series(os.path.join(out, "series.csv"), result)
    write_identification_data(os.path.join(out, "identification.csv"), result)
    start = config.seeker.start_step * config.sample_time if config.seeker.start_step >= 0 else None
    plot_run(result.time, result["delta_hat"], result["theta"], result["cost"], result["gradient"],
             os.path.join(out, "run.png"),
             title=f"{config.plant.model} model, true δ = {config.plant.true_dead_zone:g}, K = {config.seeker.gain:g}",
             true_dead_zone=config.plant.true_dead_zone, es_start_s=start, extra=extra_panels(result.signals))
    write_json(os.path.join(out, "summary.json"), summary)
