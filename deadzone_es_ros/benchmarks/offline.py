"""``deadzone-es bench offline``: throughput of the offline simulator, single and batched.

Prints steps per second for one simulation and for a batch of B configurations, measured in
the same process one after the other, and their ratio.
"""

from __future__ import annotations

import json
import time

import numpy as np

from ..io.parameter_files import default_config_path, load_config


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--t-end", type=float, default=1000.0, metavar="S", help="simulated time per run")
    parser.add_argument("--batch", type=int, default=64, help="runs in the batched simulation")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many timings")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def _best(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main(args) -> int:
    from ..core.simulation import simulate, simulate_batch   # here, so building the CLI parser stays light

    paths = args.config or [default_config_path()]
    config = load_config(paths, **{"simulation.t_end": args.t_end})
    steps = config.steps
    gains = np.linspace(0.5, 5.0, args.batch)
    single_s = _best(lambda: simulate(config), args.repeat)
    batch_s = _best(lambda: simulate_batch(config, gain=gains), args.repeat)
    figures = {
        "steps_per_run": steps,
        "single_wall_s": single_s,
        "single_steps_per_s": steps / single_s,
        "single_x_real_time": steps * config.sample_time / single_s,
        "batch": args.batch,
        "batch_wall_s": batch_s,
        "batch_steps_per_s": args.batch * steps / batch_s,
        "batch_speedup_per_step": (args.batch * steps / batch_s) / (steps / single_s),
    }
    print(f"offline simulator, {config.plant.model} model, {steps} steps per run (best of {args.repeat})")
    print(f"  one run       : {single_s:8.3f} s  {figures['single_steps_per_s']:12,.0f} steps/s"
          f"  ({figures['single_x_real_time']:,.0f}x real time)")
    print(f"  batch of {args.batch:<4d}: {batch_s:8.3f} s  {figures['batch_steps_per_s']:12,.0f} steps/s"
          f"  ({figures['batch_speedup_per_step']:.1f}x the single-run throughput)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)
    return 0
