"""``deadzone-es bench es``: convergence time of every gradient estimator, per model and δ̂(0).

Convergence time = the time after the ES start from which δ̂ stays within ±tol of the true δ
to the end of the run (∞ when it is outside at the end). Each (estimator, model) pair is one
batched simulation over the start values δ̂(0) (rows), so a table costs a few seconds.

Every estimator runs with its own preset (registered with it: :data:`PRESETS`) on top of the
model's parameter files (registered with the model: ``core.models.model_files``): the thesis's
MOPP as printed, the dither-based estimators on a shorter dither, the secant estimator with
``config/fast.yaml``. The models are the registered linear ones (``core.models.linear_models``).
"""

from __future__ import annotations

import json
import time

import numpy as np

from ..core.estimators import BENCH_PRESETS, ESTIMATORS, bench_preset
from ..core.models import linear_models, model_files
from ..io.parameter_files import default_config_path, load_config

#: estimator -> (parameter files added after the model's, overrides): the presets registered
#: with each estimator (core.estimators.register_estimator), extension modules' included.
PRESETS = BENCH_PRESETS


def convergence_time(delta_hat: np.ndarray, target, start_step: int, sample_time: float,
                     tol: float = 0.1) -> np.ndarray:
    """Per row: seconds after ``start_step`` from which |δ̂ − target| ≤ tol until the end
    (0 if it never leaves, ∞ if it is outside at the end; NaN if the run ends before
    ``start_step``: extremum seeking never ran, so nothing converged)."""
    delta_hat = np.atleast_2d(delta_hat)[:, start_step:]
    if delta_hat.shape[1] == 0:
        return np.full(delta_hat.shape[0], np.nan)
    outside = np.abs(delta_hat - np.reshape(np.asarray(target, float), (-1, 1))) > tol
    out = np.zeros(delta_hat.shape[0])
    for row in range(delta_hat.shape[0]):
        bad = np.nonzero(outside[row])[0]
        if bad.size and bad[-1] == delta_hat.shape[1] - 1:
            out[row] = np.inf
        elif bad.size:
            out[row] = (bad[-1] + 1) * sample_time
    return out


def model_config(model: str, estimator: str, es_time: float, **overrides):
    """The configuration of ``estimator``'s preset on ``model``, ES running ``es_time`` s."""
    files, preset = bench_preset(estimator)
    paths = [default_config_path(name) for name in model_files(model) + files]
    base = load_config(paths)
    values = {"extremum_seeker.estimator": estimator, **preset, **overrides}
    start = values.get("extremum_seeker.start_time", base.parameters["extremum_seeker.start_time"])
    values.setdefault("simulation.t_end", float(start) + es_time)
    return base.with_overrides(**values)


def run_cases(model: str, estimator: str, starts, es_time: float, true_dead_zone: float = 2.0, **overrides):
    """One batched run of ``starts``; returns (result, convergence times, final J)."""
    from ..core.simulation import simulate_batch

    config = model_config(model, estimator, es_time, true_dead_zone=float(true_dead_zone), **overrides)
    result = simulate_batch(config, delta_hat_initial=np.asarray(starts, float))
    times = convergence_time(result["delta_hat"], true_dead_zone, config.seeker.start_step, config.sample_time)
    tail = max(1, int(round(2.0 / config.sample_time)))
    return result, times, result["cost"][:, -tail:].mean(axis=1)


def add_arguments(parser) -> None:
    parser.add_argument("--estimators", default=",".join(ESTIMATORS),
                        help="comma-separated estimators (the registered ones)")
    parser.add_argument("--models", default=",".join(linear_models()),
                        help="comma-separated models (the registered linear ones)")
    parser.add_argument("--starts", default="0,1,3,4", help="comma-separated delta_hat(0) values")
    parser.add_argument("--es-time", type=float, default=100.0, metavar="S", help="seconds of ES per run")
    parser.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    parser.add_argument("--cases", default="table",
                        help="comma-separated: table (the estimators above), noise-free, noise, step, ramp, "
                             "hour, twin (issue 20's goals for config/robust.yaml, goal beside result; twin: "
                             "on the nonlinear twin against its static map's minimum), or all")


def _cell(value: float) -> str:
    return "—" if not np.isfinite(value) else f"{value:.1f}"


def check_arguments(args):
    """Every flag before any work (one line, exit 2): (estimators, models, starts)."""
    from ..cli.verbs._common import check_number, check_output, name_list, number_list
    from ..core.parameters import SPECS

    estimators = name_list(args.estimators, "--estimators", SPECS["extremum_seeker.estimator"].allowed())
    models = name_list(args.models, "--models", linear_models())
    starts = number_list(args.starts, "--starts", "extremum_seeker.delta_hat_initial")
    check_number(args.es_time, "--es-time", 0.0, exclusive=True)
    check_output(args.json, "--json")
    for estimator in estimators:                   # a run too long, a preset refused: before the table
        for model in models:
            model_config(model, estimator, args.es_time)
    return estimators, models, starts


def main(args) -> int:
    from .es_cases import ALL, parse_cases, run_cases as run_goal_cases

    cases = parse_cases(",".join(ALL) if args.cases.strip() == "all" else args.cases)   # one line, exit 2
    goals = [name for name in cases if name != "table"]
    estimators, models, starts = check_arguments(args)
    rows, total = ([], 0.0) if "table" not in cases else _table(estimators, models, starts, args.es_time)
    goal_rows = []
    if goals:
        goal_rows, goal_wall = run_goal_cases(goals)
        total += goal_wall
        print(f"cases wall time {goal_wall:.1f} s")
    if args.json:
        from ..cli.verbs._common import write_json

        write_json(args.json, json.loads(json.dumps({"rows": rows, "cases": goal_rows, "wall_s": total},
                                                    default=lambda v: None if not np.isfinite(v) else v)))
    return 0


def _table(estimators, models, starts, es_time):
    rows = []
    begin = time.perf_counter()
    header = "| estimator | model | " + " | ".join(f"δ̂0={s:g}" for s in starts) + " | wall [s] |"
    print(f"time [s] after ES start until delta_hat stays within ±0.1 of delta = 2 ({es_time:g} s of ES; "
          "— = not within at the end)")
    print(header)
    print("|" + "---|" * (len(starts) + 3))
    for estimator in estimators:
        for model in models:
            t0 = time.perf_counter()
            result, times, final_cost = run_cases(model, estimator, starts, es_time)
            wall = time.perf_counter() - t0
            rows.append({"estimator": estimator, "model": model, "starts": starts, "convergence_s": times.tolist(),
                         "final_delta_hat": result["delta_hat"][:, -1].tolist(),
                         "final_cost": final_cost.tolist(), "wall_s": wall})
            print(f"| {estimator} | {model} | " + " | ".join(_cell(t) for t in times) + f" | {wall:.2f} |",
                  flush=True)
    total = time.perf_counter() - begin
    print(f"total wall time {total:.1f} s")
    return rows, total
