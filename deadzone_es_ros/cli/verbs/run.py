"""``deadzone-es run``: the three-node ROS 2 graph (lockstep or real time), summarised.

Starts the nodes from their console scripts (see :mod:`deadzone_es_ros.orchestration`),
shows progress on stderr (one ``\\r``-rewritten line on a terminal, else a line every 10 % of
the run), and prints the same JSON summary keys as ``simulate`` (computed by
:func:`~deadzone_es_ros.summary.summarize_series` on what the observer received) plus
``mode`` and ``topics`` ({topic: {count, rate_hz}}). SIGINT, SIGTERM and SIGHUP stop the
nodes and still print the summary so far, with ``stopped_reason`` "interrupted (SIGTERM)"
etc., and exit status 1.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
import time

import numpy as np

from ..errors import CliError
from ...core.config import build_config
from ._common import (add_experiment_arguments, check_output, namespace_argument, overrides_from_args,
                      raw_parameters, write_json)

HELP = "run the three-node ROS 2 graph (lockstep or real time) and summarise it"


def add_arguments(parser) -> None:
    add_experiment_arguments(parser)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep: as fast as the graph goes, bit-identical to simulate (default); "
                             "realtime: the plant steps on a wall-clock timer")
    parser.add_argument("--record", metavar="BAG", help="also record every topic into this bag (recorder node)")
    parser.add_argument("--out", metavar="DIR", help="write run.png and summary.json into DIR")
    parser.add_argument("--log-dir", metavar="DIR",
                        help="node logs and pids.json (the node PIDs) here (default: a temporary directory)")
    parser.add_argument("--namespace", default="/", metavar="NS", type=namespace_argument,
                        help="run the graph in this ROS namespace (/robot1: /robot1/theta …; /clock stays global)")
    parser.add_argument("--compose", action="store_true",
                        help="run the three nodes in one process (graph_container): the same numbers; in "
                             "lockstep with intra-process comms and the recorder composed too (several times "
                             "faster, see README 'Performance'); a node can then not be restarted alone")
    parser.add_argument("--match-timeout", type=float, default=60.0, metavar="S",
                        help="how long the nodes may take to start and find each other (default: 60 s)")


# -- progress ---------------------------------------------------------------------------------------
def format_duration(seconds: float | None) -> str:
    """``m:ss`` (``h:mm:ss`` from an hour on); '-' when unknown."""
    if seconds is None or not math.isfinite(seconds) or seconds < 0:
        return "-"
    total = int(round(seconds))
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


def format_progress(fraction: float, sim_s: float, t_end: float, delta_hat: float | None,
                    cost: float | None, x_real_time: float | None, eta_s: float | None,
                    width: int | None = None) -> str:
    """One progress line. ``width`` None: a plain line (ASCII, for logs); else the terminal line,
    a bar first, never longer than ``width - 1`` characters (so ``\r`` can rewrite it)."""
    fraction = min(1.0, max(0.0, fraction if math.isfinite(fraction) else 0.0))
    num = lambda v: "-" if v is None or not math.isfinite(v) else f"{v:.4f}"  # noqa: E731
    speed = "-" if x_real_time is None or not math.isfinite(x_real_time) else f"{x_real_time:.1f}"
    percent = f"{100 * fraction:3.0f}%"
    clock = f"{sim_s:.1f}/{t_end:g} s"
    if width is None:
        return (f"{percent}  t = {clock}  delta_hat = {num(delta_hat)}  J = {num(cost)}  "
                f"x{speed} real time  ETA {format_duration(eta_s)}")
    info = (f" {percent}  t {clock}  \u03b4\u0302 {num(delta_hat)}  J {num(cost)}  "
            f"\u00d7{speed}  ETA {format_duration(eta_s)}")
    room = width - 1 - len(info) - 2            # what is left for the bar inside [ ]
    if room < 5:
        return info.strip()[:max(0, width - 1)]
    bar = min(room, 40)
    filled = int(round(fraction * bar))
    return f"[{'#' * filled}{'.' * (bar - filled)}]{info}"


class ProgressSteps:
    """When a plain progress line is due: once each time the run passes another ``step`` of
    its length (10 %, 20 %, … 100 %), however far one poll jumps."""

    def __init__(self, step: float = 0.1):
        self.step = float(step)
        self.count = int(round(1.0 / self.step))
        self.reached = 0                          # steps already announced

    def due(self, fraction: float) -> bool:
        k = min(self.count, int(math.floor(fraction / self.step + 1e-9))) if math.isfinite(fraction) else 0
        if k > self.reached:
            self.reached = k
            return True
        return False


class Progress:
    """``graph.run(progress=...)``: one ``\r``-rewritten line on a terminal, else a plain line
    every 10 % of the run (and one at the end)."""

    def __init__(self, t_end: float, stream=None, tty: bool | None = None, clock=time.monotonic,
                 step: float = 0.1):
        self.t_end = float(t_end)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.clock = clock
        self.started = clock()
        self.steps = ProgressSteps(step)
        self._shown = 0                           # length of the terminal line on screen
        self._last_plain: float | None = None     # sim time of the last plain line
        self._frozen: float | None = None         # the run's end: the stop is no simulation

    def freeze(self) -> None:
        """The run ended now: later lines measure speed up to here."""
        self._frozen = self.clock()

    def line(self, sim_s: float, delta_hat, cost, width: int | None) -> str:
        elapsed = (self._frozen if self._frozen is not None else self.clock()) - self.started
        rate = sim_s / elapsed if elapsed > 0 and sim_s > 0 else None        # simulated s per s
        eta = max(0.0, self.t_end - sim_s) / rate if rate else None
        fraction = sim_s / self.t_end if self.t_end > 0 else 1.0
        return format_progress(fraction, sim_s, self.t_end, delta_hat, cost, rate, eta, width)

    def update(self, sim_s: float, delta_hat=None, cost=None, final: bool = False) -> None:
        if self.tty:
            width = shutil.get_terminal_size((80, 24)).columns
            text = self.line(sim_s, delta_hat, cost, width)
            pad = " " * max(0, self._shown - len(text))
            self._shown = len(text)
            self.stream.write("\r" + text + pad + ("\n" if final else ""))
        else:
            fraction = sim_s / self.t_end if self.t_end > 0 else 1.0
            if not (self.steps.due(fraction) or (final and self._last_plain != sim_s)):
                return
            self._last_plain = sim_s
            self.stream.write("  " + self.line(sim_s, delta_hat, cost, None) + "\n")
        self.stream.flush()

    def __call__(self, graph) -> None:
        obs = graph.observer
        self.update(graph.sim_time(), obs.latest("delta_hat"), obs.latest("cost"))

    def finish(self, observed, sample_time: float) -> None:
        """The final state from everything observed (``GraphResult.observed``, also for runs
        shorter than one step), ending the terminal line."""
        last = lambda name: (float(observed.series(name)[-1])  # noqa: E731
                             if name in observed.values and len(observed.series(name)) else None)
        sim_s = len(observed.values.get("theta", ())) * sample_time
        self.update(sim_s, last("delta_hat"), last("cost"), final=True)


# -- SIGTERM / SIGHUP ---------------------------------------------------------------------------
class _Interrupts:
    """While the graph runs (``armed``), SIGTERM and SIGHUP raise
    :class:`~deadzone_es_ros.ros.orchestration.processes.Terminated` (a KeyboardInterrupt) like
    Ctrl-C; while it stops and the summary is written they are only noted (the run then
    counts as interrupted). The previous handlers come back on exit; SIG_IGN (nohup) stays."""

    def __init__(self, terminated):
        self.terminated = terminated
        self.armed = True
        self.noted: list[str] = []
        self._previous: dict = {}

    def _handler(self, signum, frame) -> None:
        if self.armed:
            self.armed = False
            raise self.terminated(signum)
        self.noted.append(signal.Signals(signum).name)

    def __enter__(self) -> "_Interrupts":
        for name in ("SIGTERM", "SIGHUP"):
            signum = getattr(signal, name, None)
            if signum is None or signal.getsignal(signum) is signal.SIG_IGN:
                continue
            self._previous[signum] = signal.signal(signum, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)


def topic_rates(observed, mode: str, namespace: str = "/") -> dict:
    """{full topic name: {count, rate_hz}} as received: rate in simulated time (the observer's
    /clock at each receipt) in lockstep, in wall time in real time."""
    from ...core.topology import resolve

    out = {}
    for topic, count in sorted(observed.counts.items()):
        rate = observed.rate_hz(topic, sim_time=(mode == "lockstep"))
        out[resolve(topic, namespace)] = {"count": int(count),
                                          "rate_hz": None if rate is None else round(float(rate), 3)}
    return out


def bag_topic_rates(run) -> dict:
    """{full topic name: {count, rate_hz}} as recorded (``RecordedRun.topics``): the recorder
    stamps messages with their receive time, in simulated time in lockstep (as
    ``ros2 bag record --use-sim-time``)."""
    from ...core.summary import span_rate

    out = {}
    for topic, info in sorted(run.topics.items()):
        if not info.count:                   # a topic registered but never received
            continue
        rate = span_rate(info.count, info.first_log_time * 1e-9, info.last_log_time * 1e-9)
        out[topic] = {"count": int(info.count), "rate_hz": None if rate is None else round(float(rate), 3)}
    return out


def _series(args, seen, graph):
    """The run's series, /theta wall span and topic counts: from the bag when recording (the
    observer watched only the progress topics), else from the observer. A bag the recorder could
    not finish (full disk) gives its readable prefix; ``note`` says where the numbers come from."""
    if not args.record:
        return seen.values, seen.wall_time_s("/theta"), topic_rates(seen, args.mode, graph.namespace), ""
    from ...io.bag import BagError
    from ...io.recorded_run import load_recorded_run

    try:
        run = load_recorded_run(args.record)
    except BagError as exc:
        empty = {name: np.zeros(0) for name in ("theta", "delta_hat", "cost", "gradient")}
        return empty, None, {}, f"; the bag cannot be read: {exc}"
    note = f"; the bag is {run.truncation}" if run.truncation else ""
    return run.signals, run.wall_time_s, bag_topic_rates(run), note


def _remove_empty_bag(path: str | None) -> None:
    """Remove a bag directory the recorder created but wrote no message into."""
    from ...io.bag import BagError, BagReader

    if not path or not os.path.isdir(path):
        return
    try:
        empty = not any(info.count for info in BagReader(path).topics().values())
    except BagError:
        empty = True
    if empty:
        shutil.rmtree(path, ignore_errors=True)


def main(args) -> int:
    from ...ros.orchestration.processes import Terminated

    # SIGTERM/SIGHUP end the run like Ctrl-C: the nodes stop, the summary of what was observed
    # so far is printed with stopped_reason "interrupted (SIGTERM)", and the exit status is 1.
    with _Interrupts(Terminated) as interrupts:
        return _main(args, interrupts)


def _main(args, interrupts: _Interrupts) -> int:
    from ...ros.orchestration.graph import Graph, GraphError
    from ...ros.orchestration.processes import interruption_name
    from ...core.summary import run_summary

    params = raw_parameters(args)
    config = build_config(params)                    # one clear line before any process starts
    check_output(args.json, "--json")                # and no result lost to a bad path after it
    check_output(args.out, "--out", directory=True)
    check_output(args.log_dir, "--log-dir", directory=True)
    if args.record:
        if os.path.exists(args.record) and (not os.path.isdir(args.record) or os.listdir(args.record)):
            raise CliError(f"--record '{args.record}' already exists; choose another bag path")
        check_output(args.record, "--record")
    overrides = overrides_from_args(args)
    metadata = {"config_files": args.config, "overrides": overrides}
    print(f"deadzone-es run: {args.mode} graph, {config.plant.model} model, t_end = {config.t_end:g} s", file=sys.stderr)
    started = time.monotonic()
    try:
        # With a recorder the bag keeps the series and this process watches only what the
        # progress line shows (every reader costs each publisher a delivery per message).
        graph = Graph(args.config, overrides, mode=args.mode, record_bag=args.record, log_dir=args.log_dir,
                      match_timeout=args.match_timeout, run_metadata=metadata, namespace=args.namespace,
                      observe="progress" if args.record else "all", compose=args.compose,
                      intra_process=args.compose and args.mode == "lockstep")
        graph.start()
    except GraphError as exc:
        _remove_empty_bag(args.record)               # a failed start leaves nothing behind
        raise CliError(str(exc)) from None
    print(f"deadzone-es run: graph matched, running (node logs and pids.json in {graph.log_dir})",
          file=sys.stderr, flush=True)
    reason = "done"
    progress = Progress(config.t_end)
    try:
        reason = graph.run(progress=progress, progress_interval=0.5)
    except KeyboardInterrupt as exc:                 # Ctrl-C, or SIGTERM/SIGHUP (Terminated)
        reason = f"interrupted ({interruption_name(exc)})"
    finally:
        interrupts.armed = False                     # from here on a signal is only noted
        progress.freeze()
        result = graph.stop()
        progress.finish(result.observed, graph.sample_time)     # the final state
    if reason == "done" and interrupts.noted:
        reason = f"interrupted ({interrupts.noted[0]})"
    wall = time.monotonic() - started
    seen = result.observed
    series, wall_time_s, topics, note = _series(args, seen, graph)
    theta, delta_hat, cost = series["theta"], series["delta_hat"], series["cost"]
    steps = min(len(theta), len(delta_hat), len(cost), len(series["gradient"]))
    if steps == 0:
        raise CliError(f"no complete step observed ({reason}){note}\n{graph.log_tails()}")
    stopped = None
    if result.exit_codes.get("plant") == 3:
        stopped = "tilt limit exceeded (plant exit status 3)"
    elif reason not in ("done",):
        stopped = reason
    elif note:                  # the graph ran on, the recording did not (a full disk): say what this covers
        stopped = f"the recording ended early{note}: this summary covers its {steps} steps"
    # 3 is the plant's tilt stop (composed, the whole container's status)
    failed = {n: c for n, c in result.exit_codes.items()
              if c not in (0, None) and not (c == 3 and (n == "plant" or graph.compose))}
    summary = run_summary(series, config, wall_time_s, stopped, mode=args.mode,
                          topics=topics, exit_codes=result.exit_codes,
                          log_dir=graph.log_dir, total_wall_time_s=round(wall, 3))
    if args.record:
        summary["bag"] = args.record
        if note:
            summary["bag_note"] = note[2:]
    if args.out:
        summary["png"] = os.path.join(args.out, "run.png")
    # the result first (stdout, --json), then --out's files: a plot that cannot be written loses nothing
    write_json(args.json, summary)
    print(json.dumps(summary, indent=2, sort_keys=True), flush=True)
    if args.out:
        from ...io.plotting import extra_panels, plot_run

        start = config.seeker.start_step * config.sample_time if config.seeker.start_step >= 0 else None
        try:
            os.makedirs(args.out, exist_ok=True)
            plot_run(np.arange(steps) * config.sample_time, delta_hat[:steps], theta[:steps], cost[:steps],
                     series["gradient"][:steps], summary["png"],
                     title=f"{config.plant.model} model ({args.mode} graph), true δ = "
                           f"{config.plant.true_dead_zone:g}, K = {config.seeker.gain:g}",
                     true_dead_zone=config.plant.true_dead_zone, es_start_s=start,
                     extra=extra_panels(series, steps))
        except OSError as exc:
            raise CliError(f"cannot write into --out '{args.out}': {exc.strerror or exc}") from None
        except ValueError as exc:          # a panel series the run did not observe (extra_panels)
            raise CliError(f"cannot plot into --out '{args.out}': {exc}") from None
        write_json(os.path.join(args.out, "summary.json"), summary)
    if failed:
        for name in failed:
            print(f"deadzone-es run: {name} exited {failed[name]}; log: {graph.log_path(name)}",
                  file=sys.stderr)
        return 1
    return 1 if stopped or interrupts.noted else 0
