"""``deadzone-es bench recorder-stop``: how long a standalone recorder takes to stop on SIGINT
while a real-time graph runs (a running graph is never quiet), and what its bag holds.

For each repeat a fresh real-time graph of the three nodes runs (the orchestrator's observer on
every topic; ``tilt_limit`` 10; a stop before which the robot fell, on a loaded host, is taken
again) and a recorder is started as ``ros2 run deadzone_es_ros recorder`` starts it (a bag path and
nothing else: its run record is read from the nodes' parameter services), left to record until
``--record-s`` seconds' worth of /theta samples are in its bag, then sent SIGINT (``--signal``).
Printed per repeat, measured from the signal: **exit** (the process has exited, its bag closed),
its exit status, the messages recorded and those taken in flight at the stop, the sequence gaps
in the bag (0: nothing lost between the first message and the stop) and whether ``summarize``
reads the bag (its run record). The summary gives the median and worst exit time and the load
average the run saw.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import tempfile
import time


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--repeats", type=int, default=5, metavar="N", help="recorder stops (default 5)")
    parser.add_argument("--record-s", type=float, default=3.0, metavar="S",
                        help="seconds of /theta each recorder records before its stop (default 3)")
    parser.add_argument("--signal", choices=("SIGINT", "SIGTERM"), default="SIGINT")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def _check(args) -> None:
    from ..cli.verbs._common import check_number, check_output

    check_output(args.json, "--json")
    check_number(args.repeats, "--repeats", minimum=1, integer=True)
    check_number(args.record_s, "--record-s", minimum=0.1)
    if args.record_s > 3600:
        from ..cli.errors import CliError

        raise CliError(f"--record-s {args.record_s:g}: at most 3600")


def _bag_figures(bag: str) -> dict:
    """Messages, sequence gaps per topic and whether the bag summarises (its run record)."""
    from ..io.bag import BagError, BagReader
    from ..io.recorded_run import load_recorded_run

    reader = BagReader(bag)
    sequences: dict[str, list[int]] = {}
    for message in reader.messages():
        sequences.setdefault(message.topic, []).append(message.sequence)
    gaps = sum(max(0, b - a - 1) for seqs in sequences.values() for a, b in zip(seqs, seqs[1:]))
    stop = (reader.recording_metadata() or {}).get("stop") or {}
    try:
        load_recorded_run(bag)
        summarises = True
    except BagError:
        summarises = False
    return {"messages": sum(len(s) for s in sequences.values()), "in_flight_taken": stop.get("in_flight_taken"),
            "sequence_gaps": gaps, "complete": reader.truncation is None, "summarises": summarises}


class PlantFell(RuntimeError):
    """The loop ended (a loaded host slowed it until the robot fell): the stop is taken again."""


def _wait_for_theta(progress: str, count: int, proc: subprocess.Popen, graph, timeout_s: float = 300.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the recorder exited {proc.returncode} before its stop")
        plant = graph.process_of("plant")
        if plant is not None and plant.poll() is not None:
            raise PlantFell(f"the plant exited {plant.returncode}")
        try:
            with open(progress, encoding="utf-8") as fh:
                if json.load(fh).get("/theta", 0) >= count:
                    return
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    raise RuntimeError(f"the recorder did not record {count} /theta samples within {timeout_s:g} s")


def _one_stop(configs, work: str, name: str, record_s: float, signum: int) -> dict:
    """A fresh real-time graph, a recorder started beside it, its stop; the row of figures."""
    from ..ros.environment import RECORDER_PROGRESS_FILE, REPORT_DIR_ENV
    from ..ros.orchestration.graph import Graph, find_executable

    bag = os.path.join(work, f"{name}.bag")
    reports = os.path.join(work, f"{name}.reports")
    os.makedirs(reports)
    # tilt_limit 10 (as bench restart): a loop slowed by a loaded host goes on longer
    with Graph(configs, {"simulation.t_end": 1e6, "tilt_limit": 10.0}, mode="realtime",
               log_dir=os.path.join(work, f"{name}.graph"), match_timeout=120.0) as graph:
        env = {**graph.environment(), REPORT_DIR_ENV: reports}
        with open(os.path.join(work, f"{name}.recorder.log"), "w", encoding="utf-8") as log:
            proc = subprocess.Popen([find_executable("recorder"), "--ros-args", "-p", f"bag_path:={bag}"], env=env,
                                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            try:
                _wait_for_theta(os.path.join(reports, RECORDER_PROGRESS_FILE),
                                int(round(record_s / graph.sample_time)), proc, graph)
                start = time.monotonic()
                os.killpg(proc.pid, signum)
                status = proc.wait(timeout=120)
                exit_s = time.monotonic() - start
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
    return {"exit_s": round(exit_s, 4), "status": status, **_bag_figures(bag)}


def main(args) -> int:
    _check(args)
    from ..io.parameter_files import default_config_path

    configs = args.config or [default_config_path()]
    signum = getattr(signal, args.signal)
    work = tempfile.mkdtemp(prefix="deadzone-recorder-stop-")
    rows, fell = [], 0
    while len(rows) < args.repeats:
        try:
            row = _one_stop(configs, work, f"stop{len(rows) + 1}-{fell}", args.record_s, signum)
        except PlantFell as exc:
            fell += 1
            print(f"({exc} before the stop: the robot fell on this loaded host; again)", flush=True)
            if fell > 3 * args.repeats:
                raise RuntimeError("the robot fell before every stop: the host is too loaded") from None
            continue
        rows.append(row)
        print(f"stop {len(rows)}: exit {row['exit_s'] * 1000:.0f} ms after {args.signal}, status {row['status']}, "
              f"{row['messages']} messages ({row['in_flight_taken']} taken in flight), "
              f"{row['sequence_gaps']} sequence gaps, complete: {row['complete']}, "
              f"summarises: {row['summarises']}", flush=True)
    times = [r["exit_s"] for r in rows]
    load = os.getloadavg()
    summary = {"signal": args.signal, "repeats": args.repeats, "record_s": args.record_s,
               "exit_s_median": round(statistics.median(times), 4), "exit_s_max": round(max(times), 4),
               "load_average_1min": round(load[0], 2), "stops": rows}
    print(f"recorder stop on {args.signal} with a real-time graph running: "
          f"median {summary['exit_s_median'] * 1000:.0f} ms, worst {summary['exit_s_max'] * 1000:.0f} ms "
          f"over {args.repeats} stops (load average {load[0]:.2f})")
    if args.json:
        from ..cli.verbs._common import write_json

        write_json(args.json, summary)
    return 0 if all(r["status"] == 0 and r["complete"] and r["sequence_gaps"] == 0 for r in rows) else 1
