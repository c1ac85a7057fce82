"""The lockstep part of ``deadzone-es bench graph``: the graph's step time, recorder on, measured
side by side as separate processes and composed in one process, with the CPU each process spent
per step and a check that the recorder lost nothing.

Every figure comes from this one run. The step time is the span of the /theta samples the
orchestrator's observer received (it watches /theta alone: every reader costs each publisher a
delivery), over their number; CPU per step is each process's
user + system time (``/proc/<pid>/stat``) between the graph being matched and the last step,
over the steps; "lost" compares the bag's message counts with what a complete lockstep run
publishes (N per topic, plus one u and one δ for step N).
"""

from __future__ import annotations

import os
import shutil
import tempfile

#: Figures measured by earlier versions, for reference (README "Performance"): the first
#: session's graph, every node a process, an observer on every topic, no recorder.
PREVIOUS = {
    "readme_machine": {"x_real_time": 8.1, "step_over_rtt": 4.9,
                       "note": "first session, this machine kind, no recorder"},
    "issue_machine": {"x_real_time": 2.05, "step_over_rtt": 7.9,
                      "note": "issue 11's fresh clone on a slower machine, no recorder"},
}

#: The variants measured: name -> Graph keyword arguments.
VARIANTS = {
    "processes": {"compose": False},
    "composed": {"compose": True},
    # composed, messages between the three nodes as Python objects (graph_container
    # --use-intra-process-comms --record: the recorder composed too)
    "intra-process": {"compose": True, "intra_process": True},
}


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a process (Linux /proc), None elsewhere or once it is gone."""
    from ..ros.realtime import proc_stat_fields

    fields = proc_stat_fields(pid)
    if fields is None:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _own_cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system


def expected_counts(steps: int, mode: str = "lockstep") -> dict[str, int]:
    """What a complete lockstep run of ``steps`` publishes on each topic (at least)."""
    from ..core.topology import topics_for

    return {t.name: steps + t.per_step_extra for t in topics_for(mode)}


def run_variant(configs, t_end: float, name: str, keywords: dict) -> dict:
    """One lockstep run of ``t_end`` simulated seconds with the recorder on."""
    from ..io.bag import BagReader
    from ..ros.orchestration.graph import Graph

    work = tempfile.mkdtemp(prefix=f"deadzone-bench-{name}-")
    bag = os.path.join(work, "bag")
    try:
        with Graph(configs, {"simulation.t_end": t_end}, mode="lockstep", record_bag=bag, observe="steps",
                   log_dir=os.path.join(work, "logs"), **keywords) as graph:
            pids = {process: graph.processes[process].pid for process in graph.processes}
            before = {process: _cpu_seconds(pid) for process, pid in pids.items()}
            own_before = _own_cpu_seconds()
            reason = graph.run(timeout=max(120.0, 10 * t_end))
            after = {process: _cpu_seconds(pid) for process, pid in pids.items()}
            own_after = _own_cpu_seconds()
            result = graph.stop()
        times = result.observed.receive_times["/theta"]
        steps = graph.count("/theta")
        span = float(times[-1] - times[0]) if len(times) > 1 else float("nan")
        per_s = (len(times) - 1) / span if len(times) > 1 else float("nan")
        cpu = {process: (after[process] - before[process]) / steps * 1e6
               for process in pids if before[process] is not None and after[process] is not None and steps}
        cpu["orchestrator"] = (own_after - own_before) / steps * 1e6 if steps else None
        recorded = {topic: info.count for topic, info in BagReader(bag).topics().items()}
        lost = {topic: need - recorded.get(topic, 0) for topic, need in expected_counts(steps).items()
                if recorded.get(topic, 0) < need}
        return {"variant": name, "steps": steps, "reason": reason, "wall_s": span, "steps_per_s": per_s,
                "x_real_time": per_s * graph.sample_time, "step_time_us": 1e6 / per_s,
                "cpu_us_per_step": cpu, "cpu_us_per_step_total": sum(v for v in cpu.values() if v is not None),
                "recorded": recorded, "lost": lost, "exit_codes": result.exit_codes}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def run(configs, t_end: float) -> dict:
    """Every variant of :data:`VARIANTS`, one after the other."""
    return {name: run_variant(configs, t_end, name, keywords) for name, keywords in VARIANTS.items()}


def print_lines(figures: dict, rtt_us: float | None) -> list[str]:
    """The lockstep lines of the benchmark's report."""
    lines = []
    for name, v in figures.items():
        ratio = f"{v['step_time_us'] / rtt_us:.2f}" if rtt_us else "n/a"
        lost = "nothing lost" if not v["lost"] else f"LOST {v['lost']}"
        lines.append(f"lockstep, {name:13s}: {v['steps']} steps in {v['wall_s']:.2f} s = {v['steps_per_s']:.0f} steps/s "
                     f"= {v['x_real_time']:.2f} x real time ({v['step_time_us']:.0f} us/step = {ratio} RTT); "
                     f"recorder on, {lost}")
        cpu = ", ".join(f"{p} {us:.0f}" for p, us in v["cpu_us_per_step"].items() if us is not None)
        lines.append(f"  CPU per step [us]  : {cpu}; total {v['cpu_us_per_step_total']:.0f}")
    for key, old in PREVIOUS.items():
        lines.append(f"  earlier ({old['note']}): {old['x_real_time']:g} x real time, {old['step_over_rtt']:g} RTT per step")
    return lines
