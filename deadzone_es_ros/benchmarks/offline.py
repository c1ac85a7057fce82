"""``deadzone-es bench offline``: throughput of the offline simulator, single and batched.

Measured in one process, one after the other: one run on the compiled path (core/kernels.py,
what ``simulate`` runs), one run on the object path (the step objects the nodes run, same
bits), a batch of B configurations on the compiled path and, unless ``--no-batch-objects``,
on the object path; the kernels' compilation (in a fresh process with an empty numba cache)
and their cache load (here) are timed apart and excluded from the steps/s. The figures of the
version before the compiled path (README) are printed beside them for reference.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from ..io.parameter_files import default_config_path, load_config

#: The README's figures before the compiled kernels (issue 11): physical model, 100 000 steps,
#: 2 cores; every run then stepped the objects with BLAS products.
PREVIOUS = {"single_steps_per_s": 44_875.0, "batch": 64, "batch_steps": 100_000, "batch_wall_s": 3.259}

_COMPILE_SCRIPT = ("import time; t = time.perf_counter(); from deadzone_es_ros.core import kernels; "
                   "assert kernels.COMPILED; kernels.warm_up(); print(time.perf_counter() - t)")


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--t-end", type=float, default=1000.0, metavar="S", help="simulated time per run")
    parser.add_argument("--batch", type=int, default=64, help="runs in the batched simulation")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many timings")
    parser.add_argument("--no-batch-objects", action="store_true",
                        help="skip the batch on the object path (the slowest figure)")
    parser.add_argument("--no-compile", action="store_true",
                        help="skip timing a fresh compilation of the kernels (a separate process, several s)")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def _best(fn, repeat: int):
    """(best wall time of ``fn()``, its result)."""
    best, result = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def fresh_compile_seconds() -> float | None:
    """Seconds a new process takes to import the kernels and compile them with an empty numba
    cache (NUMBA_CACHE_DIR: a temporary directory, removed afterwards); None if it failed."""
    cache = tempfile.mkdtemp(prefix="deadzone_es_numba_")
    try:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env.pop("DEADZONE_ES_NUMBA", None)
        proc = subprocess.run([sys.executable, "-c", _COMPILE_SCRIPT], env=env, capture_output=True, text=True,
                              timeout=900)
        return float(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0 else None
    except (OSError, ValueError, IndexError, subprocess.TimeoutExpired):
        return None
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def _cache_state(kernels) -> str:
    stats = getattr(kernels.run_rows, "stats", None)
    if stats is None:
        return "compiled"
    if sum(stats.cache_hits.values()):
        return f"loaded from numba's cache ({stats.cache_path})"
    return "compiled (no cache found" + (", none can be written" if kernels.CACHE_PROBLEM else ", now cached") + ")"


def _load() -> str:
    try:
        return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    except OSError:
        return "load average n/a"


def main(args) -> int:
    # here, so building the CLI parser stays light
    from ..core import kernels
    from ..core.simulation import simulate, simulate_batch

    from ..cli.verbs._common import check_number, check_output, write_json

    check_number(args.batch, "--batch", 1, integer=True, maximum=100_000)     # every flag before any work
    check_number(args.repeat, "--repeat", 1, integer=True, maximum=1000)
    check_output(args.json, "--json")
    paths = args.config or [default_config_path()]
    config = load_config(paths, **{"simulation.t_end": args.t_end})
    steps = config.steps
    gains = np.linspace(0.5, 5.0, args.batch)
    print(f"offline simulator, {config.plant.model} model, {steps} steps per run (best of {args.repeat}); "
          f"{os.cpu_count()} CPUs, {_load()}")

    figures: dict = {"steps_per_run": steps, "batch": args.batch, "previous": PREVIOUS,
                     "numba": kernels.COMPILED}
    if kernels.COMPILED:
        fresh = None if args.no_compile else fresh_compile_seconds()
        start = time.perf_counter()
        kernels.warm_up()
        load_s = time.perf_counter() - start
        figures.update(compile_fresh_s=fresh, kernels_here_s=load_s, kernels_here=_cache_state(kernels))
        fresh_text = "not measured" if fresh is None else f"{fresh:.2f} s"
        print(f"  kernels       : first compile (new process, empty cache) {fresh_text}; here "
              f"{figures['kernels_here']} in {load_s:.2f} s — excluded from every figure below")
    else:
        print("  kernels       : numba is not installed: every run steps the objects")

    # One short untimed run first: python-control's import and first design are not the simulator's.
    simulate(config.with_overrides(**{"simulation.t_end": 10 * config.sample_time}))
    loops = []

    def run_single(path):
        result = simulate(config, path=path)
        loops.append(result.wall_time_s)           # the loop alone: no LQG design, no allocation
        return result

    compiled_s, result = _best(lambda: run_single("auto"), args.repeat)
    compiled_path, loop_s = result.extra["path"], min(loops)
    objects_s, _ = _best(lambda: simulate(config, path="objects"), args.repeat)
    batch_s, batch_result = _best(lambda: simulate_batch(config, gain=gains), args.repeat)
    figures.update(
        single_path=compiled_path,
        single_wall_s=compiled_s, single_steps_per_s=steps / compiled_s,
        single_x_real_time=steps * config.sample_time / compiled_s,
        single_loop_s=loop_s, single_loop_steps_per_s=steps / loop_s,
        objects_wall_s=objects_s, objects_steps_per_s=steps / objects_s,
        batch_path=batch_result.extra["path"], batch_wall_s=batch_s,
        batch_steps_per_s=args.batch * steps / batch_s)
    if not args.no_batch_objects:
        batch_objects_s, _ = _best(lambda: simulate_batch(config, gain=gains, path="objects"), args.repeat)
        figures.update(batch_objects_wall_s=batch_objects_s,
                       batch_objects_steps_per_s=args.batch * steps / batch_objects_s)

    previous_single = PREVIOUS["single_steps_per_s"]
    print(f"  one run ({compiled_path:<8s}): {compiled_s:8.3f} s  {figures['single_steps_per_s']:12,.0f} steps/s"
          f"  ({figures['single_x_real_time']:,.0f}x real time; {figures['single_steps_per_s'] / previous_single:.1f}x "
          f"the previous one run)")
    print(f"    its loop alone  : {loop_s:8.3f} s  {figures['single_loop_steps_per_s']:12,.0f} steps/s"
          f"  (simulate() minus the LQG design and the step objects' construction)")
    print(f"  one run (objects ): {objects_s:8.3f} s  {figures['objects_steps_per_s']:12,.0f} steps/s"
          f"  (the nodes' step objects; {figures['objects_steps_per_s'] / previous_single:.2f}x the previous one run)")
    print(f"  batch of {args.batch:<3d}({figures['batch_path']:<8s}): {batch_s:8.3f} s  "
          f"{figures['batch_steps_per_s']:12,.0f} steps/s"
          f"  ({figures['batch_steps_per_s'] / figures['single_steps_per_s']:.2f}x the first one run's throughput)")
    if "batch_objects_wall_s" in figures:
        print(f"  batch of {args.batch:<3d}(objects ): {figures['batch_objects_wall_s']:8.3f} s  "
              f"{figures['batch_objects_steps_per_s']:12,.0f} steps/s  (what a batch the kernels do not support runs)")
    print(f"  compiled / objects, one run: {objects_s / compiled_s:.1f}x")
    same_size = args.batch == PREVIOUS["batch"] and steps == PREVIOUS["batch_steps"]
    print(f"  previous (README, objects with BLAS products): one run {previous_single:,.0f} steps/s, batch of "
          f"{PREVIOUS['batch']} x {PREVIOUS['batch_steps']} steps in {PREVIOUS['batch_wall_s']:.3f} s"
          + (f" -> batch now {PREVIOUS['batch_wall_s'] / batch_s:.2f}x faster" if same_size else ""))
    write_json(args.json, figures)
    return 0
