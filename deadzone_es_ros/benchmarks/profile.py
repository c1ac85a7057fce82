"""``deadzone-es bench profile``: where the CPU of a lockstep run goes, in every process.

Runs one lockstep graph with the recorder on (separate processes, or ``--compose``d), attaches
py-spy (``py-spy record --format raw``, sampling at ``--rate`` Hz, non-blocking) to every node
process, and sorts each process's samples into a few categories by the frames on the stack:

* ``publish``      — rclpy's ``Publisher.publish``: message conversion, serialisation, the DDS write
  (an intra-process publication's own work is the node's; a composed recorder's is bag writing)
* ``take``         — taking a message out of the reader (deserialisation)
* ``wait``         — the executor's wait on its wait set (idle, or rcl/DDS wake-up work)
* ``executor``     — the rest of the executor: building the wait set, dispatch
* ``core step``    — the pure core (plant, LQG, seeker arithmetic: ``deadzone_es_ros/core``)
* ``bag writing``  — the recorder's MCAP writer
* ``node logic``   — the rest of the nodes' callbacks (guards, message fields, bookkeeping)
* ``no frame``     — samples of a thread with no Python frame on its stack (py-spy sees the
  thread but no Python code: native work outside the interpreter loop)
* ``other``        — threads outside the executor (watchdogs, DDS teardown) and the rest

It prints, per process, the share of its samples in each category and the CPU it spent per step
(``/proc``), so the two multiply into microseconds per step and category. Percentages are of
samples, which py-spy takes whether the thread computes or waits; ``wait`` is mostly idle time.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter

CATEGORIES = ("publish", "take", "wait", "executor", "core step", "bag writing", "node logic", "no frame", "other")


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--t-end", type=float, default=60.0, metavar="S", help="simulated seconds (default 60)")
    parser.add_argument("--compose", action="store_true", help="the three nodes in one process (graph_container)")
    parser.add_argument("--intra-process", action="store_true",
                        help="composed, with messages between the nodes as Python objects "
                             "(graph_container --use-intra-process-comms); implies --compose")
    parser.add_argument("--rate", type=int, default=250, metavar="HZ", help="py-spy samples per second (default 250)")
    parser.add_argument("--keep", metavar="DIR", help="keep py-spy's raw stacks (one file per process) in DIR")


def categorize(frames: list[str]) -> str:
    """The category of one sampled stack (outermost frame first), but for the executor's wait
    and take, which :func:`count_categories` tells apart by their source lines."""
    text = ";".join(frames)
    if not text.strip():
        return "no frame"
    if "BagWriter" in text or "/mcap/" in text:       # a composed recorder writes inside a publish
        return "bag writing"
    if "Publisher.publish (" in text and "rclpy/publisher.py" in text:    # inside rclpy's publish()
        return "publish"
    if "deadzone_es_ros/core/" in text:
        return "core step"
    if "spin_once" not in text:
        return "other"
    callbacks = ("on_u (", "on_theta (", "on_delta (", "on_measurement (", "on_message (", "callback (")
    return "node logic" if any(c in text for c in callbacks) else "executor"


def _wait_lines() -> dict[str, set[int]]:
    """Source lines of LeanExecutor.spin_once that wait or take (py-spy names frames by line)."""
    import inspect

    from ..ros import executor

    source, first = inspect.getsourcelines(executor.LeanExecutor.spin_once)
    lines = {"wait": set(), "take": set()}
    for offset, text in enumerate(source):
        if "ws.wait(" in text:
            lines["wait"].add(first + offset)
        if "take_message(" in text:
            lines["take"].add(first + offset)
    return lines


def main(args) -> int:
    from ..cli.errors import CliError
    from ..io.parameter_files import default_config_path
    from ..ros.orchestration.graph import Graph
    from .lockstep import _cpu_seconds, _own_cpu_seconds

    spy = shutil.which("py-spy", path=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    if spy is None:
        raise CliError("py-spy is not installed (pip install -r requirements.txt installs it)")
    from ..cli.verbs._common import check_number

    check_number(args.t_end, "--t-end", 0.0, exclusive=True, maximum=1e7)
    check_number(args.rate, "--rate", 1, integer=True, maximum=10_000)
    configs = args.config or [default_config_path()]
    from ..io.parameter_files import load_config

    load_config(configs, **{"simulation.t_end": args.t_end})     # the files and the run length, before any work
    work = tempfile.mkdtemp(prefix="deadzone-profile-")
    keep = args.keep
    if keep:
        from ..cli.verbs._common import check_output
        check_output(keep, "--keep", directory=True)
        os.makedirs(keep, exist_ok=True)
    lines = _wait_lines()
    compose = args.compose or args.intra_process
    shape = "intra-process" if args.intra_process else "composed" if compose else "separate processes"
    try:
        print(f"bench profile: lockstep, {shape}, recorder on, "
              f"py-spy at {args.rate} Hz ...", file=sys.stderr, flush=True)
        with Graph(configs, {"simulation.t_end": args.t_end}, mode="lockstep", record_bag=os.path.join(work, "bag"),
                   observe="progress", compose=compose, intra_process=args.intra_process, log_dir=os.path.join(work, "logs")) as graph:
            outputs = {name: os.path.join(keep or work, f"{name}.pyspy.txt") for name in graph.processes}
            spies = [subprocess.Popen([spy, "record", "--nonblocking", "--rate", str(args.rate), "--format", "raw",
                                       "--output", outputs[name], "--pid", str(proc.pid)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                     for name, proc in graph.processes.items()]
            time.sleep(1.0)                         # py-spy attached before the first step
            # the graph steps from its match on: the CPU is divided by the steps taken meanwhile
            steps_before = graph.count("/theta")
            before = {name: _cpu_seconds(proc.pid) for name, proc in graph.processes.items()}
            own_before = _own_cpu_seconds()
            reason = graph.run(timeout=max(120.0, 10 * args.t_end))
            after = {name: _cpu_seconds(proc.pid) for name, proc in graph.processes.items()}
            own_after = _own_cpu_seconds()
            steps = graph.count("/theta") - steps_before
            graph.stop()
        for spy_process in spies:
            try:
                spy_process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                spy_process.kill()
        print(f"lockstep run: {steps + steps_before} steps ({reason}); CPU per step from /proc over the last "
              f"{steps}, split by py-spy's samples:")
        header = "  ".join(f"{c:>11s}" for c in CATEGORIES)
        print(f"{'process':16s} {'CPU/step':>9s}  {header}")
        total = 0.0
        for name, path in outputs.items():
            counts = count_categories(path, lines) if os.path.exists(path) else Counter()
            samples = sum(counts.values())
            cpu = ((after[name] - before[name]) / steps * 1e6
                   if steps and before[name] is not None and after[name] is not None else float("nan"))
            total += cpu if cpu == cpu else 0.0
            shares = "  ".join(f"{100 * counts[c] / samples:10.1f}%" if samples else f"{'n/a':>11s}" for c in CATEGORIES)
            print(f"{name:16s} {cpu:7.0f}us  {shares}")
        own = (own_after - own_before) / steps * 1e6 if steps else float("nan")
        print(f"{'orchestrator':16s} {own:7.0f}us  (this process: its observer; py-spy does not sample it)")
        print(f"{'all processes':16s} {total + own:7.0f}us")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def count_categories(path: str, lines: dict) -> Counter:
    """py-spy's raw output (``frame;frame;… count`` lines) -> samples per category, with the executor's wait and take lines told apart by their line numbers."""
    counts: Counter = Counter()
    wait_tags = {f"executor.py:{n})" for n in lines["wait"]}
    take_tags = {f"executor.py:{n})" for n in lines["take"]}
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            stack, _, number = line.rstrip("\n").rpartition(" ")
            if not number.isdigit():
                continue
            frames = stack.split(";")
            leaf = frames[-1] if frames else ""
            if any(leaf.endswith(tag) for tag in wait_tags):
                category = "wait"
            elif any(leaf.endswith(tag) for tag in take_tags):
                category = "take"
            else:
                category = categorize(frames)
            counts[category] += int(number)
    return counts
