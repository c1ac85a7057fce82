"""``deadzone-es bench restart``: how long a crashed node takes to rejoin the running real-time loop.

A real-time graph runs (recorder off, the observer on every topic; the robot starts upright
and ``tilt_limit`` is 10 so that it survives a missing node's gap). Each node in turn is
SIGKILLed and started again with the same command, as a supervisor does, ``--repeats`` times.
For every restart it prints, measured from the kill:

* **up**: when the new process says it is up (its "up … s after the process started" log
  line: interpreter, imports, the node's set-up), read from the node's log;
* **first input**: when the new process admits its first message of the input that closes its
  loop (the plant's u, the controller's measurement, the seeker's θ), read from its
  "first message received" log line: up + the discovery of the writer it reads;
* **first output**: when the orchestrator's observer receives the new process's first sample
  of its output (the plant's θ, the controller's u, the seeker's δ̂: the first one its writer
  stamped after the kill), i.e. up + discovery + the first step it answers;
* **loop closed**: when θ and u have both advanced by 10 samples after that first output.

The issue's goal is a rejoin "within a second"; the summary gives the median and the worst
of each node next to it, and the load average the run saw.
"""

from __future__ import annotations

import os
import re
import statistics
import tempfile
import threading
import time

#: node -> the output whose first sample from the new process marks its rejoining
OUTPUT_OF = {"plant": "/theta", "controller": "/u", "extremum_seeker": "/delta_hat"}

#: node -> the input whose first message the new process admits closes its loop
INPUT_OF = {"plant": "/u", "controller": "/measurement", "extremum_seeker": "/theta"}


def _logged_at(pattern: str, text: str) -> float | None:
    """The wall time (s) of the first log line ``[stamp] [node]: <pattern>`` in ``text``."""
    match = re.search(r"\[(\d+\.\d+)\] \[[^\]]+\]: " + pattern, text)
    return float(match.group(1)) if match else None


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--repeats", type=int, default=3, metavar="N", help="restarts per node (default 3)")
    parser.add_argument("--nodes", default=",".join(OUTPUT_OF), metavar="LIST",
                        help=f"comma-separated nodes to restart (default {','.join(OUTPUT_OF)})")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def _check(args) -> list[str]:
    from ..cli.errors import CliError
    from ..cli.verbs._common import check_output

    check_output(args.json, "--json")
    nodes = [n.strip() for n in args.nodes.split(",") if n.strip()]
    unknown = [n for n in nodes if n not in OUTPUT_OF]
    if unknown or not nodes:
        raise CliError(f"--nodes: unknown node(s) {', '.join(unknown) or '(none)'}; "
                         f"choose from {', '.join(OUTPUT_OF)}")
    if args.repeats < 1:
        raise CliError(f"--repeats must be >= 1, not {args.repeats}")
    return nodes


class WriterStamps:
    """A reader per output topic on the observer's node (its executor runs the callbacks) that
    keeps each sample's receive time and its writer's source timestamp: the benchmark's own,
    so the observer every graph run has keeps its per-message cost."""

    def __init__(self, g):
        from ..core.topology import BY_NAME
        from ..ros.message_types import message_class
        from ..ros.qos import topic_qos

        self.lock = threading.Lock()
        self.samples: dict[str, list[tuple[float, int]]] = {topic: [] for topic in set(OUTPUT_OF.values())}
        for topic, kept in self.samples.items():
            g.observer.node.create_subscription(message_class(BY_NAME[topic].type), g.observer.resolved[topic],
                                                self._keeper(kept), topic_qos(topic), raw=True)

    def _keeper(self, kept: list):
        def callback(data, info):
            with self.lock:
                kept.append((time.monotonic(), info.get("source_timestamp", 0)))
        return callback

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.samples[topic])

    def first_after(self, topic: str, wall_ns: int, start: int = 0) -> float | None:
        """Receive time (monotonic s) of the first ``topic`` sample, from index ``start`` on,
        that its writer stamped after ``wall_ns`` (system clock): a restarted node's first."""
        with self.lock:
            return next((t for t, stamp in self.samples[topic][start:] if stamp > wall_ns), None)


def restart_once(g, stamps: WriterStamps, node: str, timeout_s: float = 60.0) -> dict:
    """Restart ``node`` of the running graph ``g``; the rejoin times in seconds (see the module)."""
    from ..ros.orchestration.processes import wait_until

    obs = g.observer
    topic = OUTPUT_OF[node]
    wait_until(lambda: all(obs.count(t) > 0 for t in ("/theta", "/u")), timeout_s, "the loop running")
    before = {t: obs.count(t) for t in ("/theta", "/u")}
    wait_until(lambda: all(obs.count(t) >= before[t] + 50 for t in before), timeout_s, "the loop running")
    known = stamps.count(topic)
    log_offset = len(g.log_text(node))
    gone, gone_wall = time.monotonic(), time.time()
    g.restart(node)                        # SIGKILL, reaped, the same command again
    # the new process's first sample: the first its writer stamped after the kill
    first = wait_until(lambda: stamps.first_after(topic, int(gone_wall * 1e9), known), timeout_s,
                  f"{node}'s first {topic}")
    counts = {t: obs.count(t) for t in ("/theta", "/u")}
    wait_until(lambda: all(obs.count(t) >= counts[t] + 10 for t in counts), timeout_s, "the loop closed")
    closed = time.monotonic()
    log = g.log_text(node)[log_offset:]
    up = _logged_at(r"up [0-9.]+ s after the process started", log)
    heard = _logged_at(re.escape(f"{INPUT_OF[node]}: first message received"), log)
    return {"node": node, "up_s": None if up is None else up - gone_wall,
            "first_input_s": None if heard is None else heard - gone_wall,
            "first_output_s": first - gone, "loop_closed_s": closed - gone}


def main(args) -> int:
    from ..io.parameter_files import default_config_path
    from ..ros.orchestration.graph import Graph
    from ..ros.orchestration.processes import wait_until

    nodes = _check(args)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    configs = args.config or [default_config_path()]
    load = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-restart-") as logs:
        g = Graph(configs, {"simulation.t_end": 1000.0, "tilt_limit": 10.0,
                            "physical.initial_state": [0.0, 0.0, 0.0, 0.0]},
                  mode="realtime", log_dir=logs, match_timeout=120.0)
        g.start()
        try:
            stamps = WriterStamps(g)
            wait_until(lambda: all(stamps.count(OUTPUT_OF[n]) for n in nodes), 120.0, "the benchmark's readers matched")
            for node in nodes:
                for _ in range(args.repeats):
                    row = restart_once(g, stamps, node)
                    rows.append(row)
                    up, heard = (("n/a" if row[key] is None else f"{row[key]:.2f} s")
                                 for key in ("up_s", "first_input_s"))
                    print(f"restart {node:16s}: up {up}, first {INPUT_OF[node]} {heard}, first output "
                          f"{row['first_output_s']:.2f} s, loop closed {row['loop_closed_s']:.2f} s", flush=True)
        finally:
            result = g.stop()
    summary = {}
    for node in nodes:
        firsts = [r["first_output_s"] for r in rows if r["node"] == node]
        ups = [r["up_s"] for r in rows if r["node"] == node and r["up_s"] is not None]
        summary[node] = {"first_output_median_s": statistics.median(firsts), "first_output_max_s": max(firsts),
                         "up_median_s": statistics.median(ups) if ups else None}
        print(f"{node:16s}: first output median {summary[node]['first_output_median_s']:.2f} s, "
              f"worst {summary[node]['first_output_max_s']:.2f} s (goal: within 1 s); up median "
              + ("n/a" if not ups else f"{summary[node]['up_median_s']:.2f} s"))
    print(f"({os.cpu_count()} cpus, load average {load:.2f} at start; exit codes {result.exit_codes})")
    if args.json:
        from ..cli.verbs._common import write_json
        write_json(args.json, {"restarts": rows, "summary": summary, "load_average_at_start": load,
                               "cpus": os.cpu_count()})
    return 0

