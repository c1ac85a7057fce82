"""``deadzone-es bench graph``: timing of the node graph, every figure measured in this one run.

1. Lockstep (:mod:`.lockstep`): steps/s and × real time of the 3-node graph with the recorder
   on, as separate processes, composed in one (``graph_container``) and composed with
   intra-process comms and the recorder (``--use-intra-process-comms --record``), each process's
   CPU per step, and the bag checked for losses; the earlier versions' figures for reference.
2. Floor: rclpy ping-pong round trip between two processes (Float64, the graph's QoS), median
   and p99: both processes on the nodes' LeanExecutor (the floor the graph runs against), then
   the echo process on SingleThreadedExecutor and, if present, rclpy's EventsExecutor; the
   ratio lockstep step time / lean ping-pong RTT (a step is 3 hops in series).
3. Real time (``--realtime-seconds``, 20 by default; the recorder on unless ``--no-record``):
   /theta period jitter |Δt − Ts| at the observer (receive side) and at the plant (send side,
   and each tick's lateness against t_0 + k·Ts), control latency (measurement published → u
   received by the plant: the reception stamp of its reader, since the plant takes u at each
   tick) and the controller's share of it (measurement received → u published), each as
   p50/p90/p99/p99.9/max; late controls, missed steps, what ``configure_realtime`` could do in
   each node; ``--histogram FILE`` plots the distributions
   (log-scale counts, goal lines at 0.5 ms and 1 ms). ``--realtime-only`` skips parts 1 and 2.
   As a soak (``--realtime-seconds 600``): the resident memory of every process, sampled every
   10 s (its growth after the first minute), and the bag's count per topic against what the
   publishing node says it published (recorded = published).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np

from ..ros.environment import PARENT_PID_ENV, exit_with_parent


#: The machine probe's default period [us]: a wake-up every 7.3 ms drifts across the 10 ms loop
#: (at 10 ms it would preempt the same instant of every control, or never), and sees any stall
#: longer than that, which is what a late control takes.
PROBE_PERIOD_US = 7300.0


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--lockstep-t-end", type=float, default=60.0, metavar="S",
                        help="simulated seconds of the lockstep run (default 60)")
    parser.add_argument("--realtime-seconds", type=float, default=20.0, metavar="S",
                        help="wall seconds of the real-time run (default 20)")
    parser.add_argument("--pings", type=int, default=2000, help="ping-pong round trips per executor")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--realtime-only", action="store_true",
                        help="only the real-time run (no lockstep run, no ping-pong)")
    parser.add_argument("--histogram", metavar="FILE",
                        help="write a PNG of the real-time distributions (jitter, lateness, control latency)")
    parser.add_argument("--no-record", action="store_true",
                        help="real-time run without the recorder (default: recorder on, into a temporary bag)")
    parser.add_argument("--realtime-priority", type=int, default=None, metavar="P",
                        help="realtime.priority for every node (SCHED_FIFO 1-99 where permitted; default: "
                             "the parameter files')")
    parser.add_argument("--probe-period-us", type=float, default=PROBE_PERIOD_US, metavar="US",
                        help="the machine probe's wake-up period, one probe per CPU at the highest SCHED_FIFO "
                             f"priority granted (default {PROBE_PERIOD_US:g}: little load on the graph, and no divisor "
                             "or multiple of the 10 ms loop, so it does not lock onto one phase of it; 0: no probe)")


def _pct(values, q) -> float | None:
    from ..core.summary import percentiles

    return percentiles(values, (q,))[f"p{q}"]


# -- ping-pong -----------------------------------------------------------------------------------
def echo_main(executor_kind: str) -> int:
    """Child process: echo /bench_ping to /bench_pong until SIGINT/SIGTERM."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from std_msgs.msg import Float64

    from ..ros.qos import qos_profile
    from ..core.topology import DATA_QOS as _DATA
    DATA_QOS = qos_profile(_DATA)

    exit_with_parent(hard=True)     # a benchmark that dies takes its echo along (SIGKILL: nothing to save)
    rclpy.init()
    node = rclpy.create_node("bench_echo", start_parameter_services=False)
    pub = node.create_publisher(Float64, "/bench_pong", DATA_QOS)
    node.create_subscription(Float64, "/bench_ping", pub.publish, DATA_QOS)
    priority = int(os.environ.get(ECHO_PRIORITY_ENV, "0") or 0)
    if priority:                  # the real-time nodes' treatment (bench graph's floor at SCHED_FIFO)
        from ..ros.realtime import configure_realtime
        report = configure_realtime(priority=priority, lock_memory=True, gc_mode="freeze", switch_interval=1e-4)
        if not report.applied.get("sched_fifo"):
            print(f"{ECHO_REFUSED}: " + report.lines[0], file=sys.stderr, flush=True)
    if executor_kind == "events":
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    elif executor_kind == "lean":
        from ..ros.executor import LeanExecutor
        executor = LeanExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():           # not spin(): rclpy's EventsExecutor does not return on SIGINT/SIGTERM
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


#: The echo process's SCHED_FIFO priority (0: normal), for the real-time floor.
ECHO_PRIORITY_ENV = "DEADZONE_ES_BENCH_ECHO_PRIORITY"
#: The priority of the floor measured at SCHED_FIFO: the controller's in config/realtime.yaml.
FLOOR_PRIORITY = 70
#: What the echo process says on stderr when it did not get SCHED_FIFO.
ECHO_REFUSED = "echo: SCHED_FIFO refused"


def _fifo_all_threads(priority: int) -> dict | None:
    """Every thread of this process at SCHED_FIFO ``priority``; returns what each had before (for
    :func:`_restore_threads`), or None when refused (nothing is left changed)."""
    from ..ros.realtime import RealOs

    system = RealOs()
    before = {}
    try:
        for tid in system.threads():
            try:
                before[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid))
                system.set_fifo(tid, priority)
            except ProcessLookupError:
                continue
    except (AttributeError, OSError, NotImplementedError):
        _restore_threads(before)
        return None
    return before


def _restore_threads(before: dict) -> None:
    for tid, (policy, param) in before.items():
        try:
            os.sched_setscheduler(tid, policy, param)
        except OSError:
            continue


def ping_pong(executor_kind: str, pings: int, env: dict, timeout_s: float = 60.0, priority: int = 0) -> dict:
    """Round trips from this process through an echo process; both on the graph nodes'
    LeanExecutor for ``lean``, else this side on SingleThreadedExecutor. ``priority`` > 0: both
    processes at SCHED_FIFO (the echo also with the nodes' other real-time measures) for the
    round trips, where permitted: the floor of a real-time control latency."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from ..ros.qos import qos_profile
    from ..core.topology import DATA_QOS as _DATA
    DATA_QOS = qos_profile(_DATA)

    child = subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.benchmarks.graph", "--echo", executor_kind],
                             env={**env, ECHO_PRIORITY_ENV: str(priority), PARENT_PID_ENV: str(os.getpid())},
                             start_new_session=True,
                             stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]), signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("bench_ping", context=context, start_parameter_services=False)
    got = []
    node.create_subscription(Float64, "/bench_pong", lambda m: got.append(m.data), DATA_QOS)
    pub = node.create_publisher(Float64, "/bench_ping", DATA_QOS)
    if executor_kind == "lean":
        from ..ros.executor import LeanExecutor
        executor = LeanExecutor(context=context)
    else:
        executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    rtts = []
    status = "ok"
    policies = None
    try:
        deadline = time.monotonic() + 20
        while (pub.get_subscription_count() < 1 or not got) and time.monotonic() < deadline:
            pub.publish(Float64(data=-1.0))          # warm-up until the echo answers
            executor.spin_once(timeout_sec=0.1)
        if not got:
            status = "echo never answered"
        policies = _fifo_all_threads(priority) if priority and status == "ok" else None
        if priority and status == "ok" and policies is None:
            status = "SCHED_FIFO refused"
        stop_at = time.monotonic() + timeout_s
        for i in range(pings if status == "ok" else 0):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(Float64(data=float(i)))
            while float(i) not in got:
                executor.spin_once(timeout_sec=0.5)
                if time.monotonic() > stop_at:
                    status = f"stalled after {i} round trips"
                    break
            if status != "ok":
                break
            rtts.append(time.perf_counter() - t0)
    finally:
        if policies:
            _restore_threads(policies)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        os.killpg(child.pid, signal.SIGINT)
        try:
            child.wait(timeout=3)
            exit_note = f"exit {child.returncode} on SIGINT"
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
            exit_note = "ignored SIGINT for 3 s (SIGKILL)"
        try:
            echo_said = child.stderr.read() if child.stderr else ""
        except (OSError, ValueError):
            echo_said = ""
    if priority and ECHO_REFUSED in echo_said and status == "ok":
        status = "echo: SCHED_FIFO refused (not a floor at that priority)"
    return {"executor": executor_kind, "priority": priority, "status": status, "round_trips": len(rtts),
            "rtt_median_us": None if not rtts else _pct(rtts, 50) * 1e6,
            "rtt_p99_us": None if not rtts else _pct(rtts, 99) * 1e6, "echo_process": exit_note}


# -- graph runs ----------------------------------------------------------------------------------
def lockstep_run(configs, t_end: float) -> dict:
    """Lockstep with the recorder on, in each shape of :data:`.lockstep.VARIANTS`."""
    from . import lockstep

    return lockstep.run(configs, t_end)


GOALS_US = {"period_jitter": 500.0, "control_latency": 1000.0}
_QS = (50, 90, 99, 99.9)


def _dist(values_us) -> dict:
    """p50/p90/p99/p99.9/max of a sample [us] (None entries when it is empty)."""
    v = np.asarray(values_us, dtype=float)
    if v.size == 0:
        return {**{f"p{q}": None for q in _QS}, "max": None, "n": 0}
    return {**{f"p{q}": float(np.percentile(v, q)) for q in _QS}, "max": float(v.max()), "n": int(v.size)}


def rss_kib(pid: int) -> int | None:
    """Resident memory of process ``pid`` [KiB] (field 24 of Linux /proc/<pid>/stat, in pages);
    None where it cannot be read."""
    from ..ros.realtime import proc_stat_fields

    fields = proc_stat_fields(pid)
    if fields is None:
        return None
    return int(fields[21]) * os.sysconf("SC_PAGE_SIZE") // 1024


def rss_summary(samples: list[tuple[float, int]], settle_s: float = 60.0) -> dict:
    """First, last and largest RSS [KiB] of ``(t, kib)`` samples and the growth [KiB/min] of a
    straight line fitted to those after ``settle_s`` (start-up allocations; all of them in a
    shorter run)."""
    if not samples:
        return {"first_kib": None, "last_kib": None, "max_kib": None, "growth_kib_per_min": None,
                "fit_from_s": None, "n": 0}
    t = np.array([s[0] for s in samples], dtype=float)
    kib = np.array([s[1] for s in samples], dtype=float)
    settled = t >= settle_s if (t >= settle_s).sum() >= 3 else np.ones_like(t, dtype=bool)
    growth = float(np.polyfit(t[settled], kib[settled], 1)[0] * 60) if settled.sum() >= 2 else None
    return {"first_kib": int(kib[0]), "last_kib": int(kib[-1]), "max_kib": int(kib.max()),
            "growth_kib_per_min": growth, "fit_from_s": float(t[settled][0]), "n": int(t.size)}


def recorded_vs_published(bag_path: str, reports: dict) -> dict:
    """``{topic: {"recorded": n, "published": m}}`` for every topic a node says it published
    (its report's ``published``) against the bag's count."""
    from ..io.bag import BagReader

    recorded = {name: info.count for name, info in BagReader(bag_path).topics().items()}
    out = {}
    for report in reports.values():
        for topic, count in (report.get("published") or {}).items():
            out[topic] = {"recorded": recorded.get(topic, 0), "published": int(count)}
    return dict(sorted(out.items()))


def realtime_run(configs, seconds: float, record: bool = True, overrides: dict | None = None,
                 probe_period_us: float = PROBE_PERIOD_US) -> dict:
    """The real-time graph for ``seconds`` of wall time (recorder on unless ``record`` is False),
    with a progress line every 10 s; the distributions it measured."""
    import shutil
    import tempfile

    from ..ros.orchestration.graph import Graph

    bag_dir = tempfile.mkdtemp(prefix="bench-graph-bag-") if record else None
    params = {"simulation.t_end": 10 * seconds + 100, **(overrides or {})}
    started = time.monotonic()
    memory: dict[str, list[tuple[float, int]]] = {}

    def sample_memory(graph):
        now = time.monotonic() - started
        pids = {name: proc.pid for name, proc in graph.processes.items() if proc.poll() is None}
        pids["orchestrator"] = os.getpid()
        for name, pid in pids.items():
            kib = rss_kib(pid)
            if kib is not None:
                memory.setdefault(name, []).append((now, kib))

    def progress(graph):
        sample_memory(graph)
        print(f"bench graph: real time {time.monotonic() - started:.0f}/{seconds:.0f} s, "
              f"{graph.observer.count('/theta')} θ msgs", file=sys.stderr, flush=True)

    probe_dir = tempfile.mkdtemp(prefix="bench-graph-probe-")
    probes = start_machine_probes(probe_dir, probe_period_us) if probe_period_us else {}
    try:
        # with the recorder, the observer watches θ, δ̂ and J only (all this benchmark reads is /theta):
        # every other reader would cost the nodes a delivery per message
        with Graph(configs, params, mode="realtime", record_bag=os.path.join(bag_dir, "bag") if bag_dir else None,
                   observe="progress" if bag_dir else "all") as graph:
            # the measuring instrument (this process's observer thread) gets the nodes' treatment too
            from ..ros.realtime import configure_realtime
            observer_setup = configure_realtime(priority=params.get("realtime.priority", 0), gc_mode="freeze",
                                                switch_interval=1e-4).lines
            started = time.monotonic()
            reason = graph.run(wall_duration=seconds, progress=progress, progress_interval=10.0)
            sample_memory(graph)
            result = graph.stop()
        recording = recorded_vs_published(os.path.join(bag_dir, "bag"), result.reports) if bag_dir else {}
    finally:
        machine = stop_machine_probes(probes)
        shutil.rmtree(probe_dir, ignore_errors=True)
        if bag_dir:
            shutil.rmtree(bag_dir, ignore_errors=True)
    ts = graph.sample_time
    periods = np.diff(result.observed.receive_times["/theta"])
    jitter_us = np.abs(periods - ts) * 1e6
    plant = result.reports.get("plant", {})
    controller = result.reports.get("controller", {})
    seeker = result.reports.get("extremum_seeker", {})
    # what configure_realtime did in each node: its "real time: ..." lines (one per measure) in the node's log
    setups = {name: [line.split("]: real time: ", 1)[1] for line in log.splitlines() if "]: real time: " in line]
              for name, log in result.logs.items()}
    setups = {name: lines for name, lines in setups.items() if lines}
    setups["observer (this process)"] = observer_setup
    return {"reason": reason, "seconds": seconds, "recorder": record,
            "theta_messages": int(result.observed.counts["/theta"]),
            "theta_rate_hz": result.observed.rate_hz("/theta"),
            "theta_period_jitter_us": _dist(jitter_us),
            "seeker_theta_jitter_us": seeker.get("theta_receive_jitter_us"),
            "machine": machine, "on_stalls": on_stalls(plant, machine),
            "send_period_jitter_us": plant.get("send_period_jitter_us"),
            "tick_lateness_us": plant.get("tick_lateness_us"),
            "control_latency_us": plant.get("control_latency_us", {}), "late_controls": plant.get("late_controls"),
            "controller_answer_us": controller.get("answer_us"),
            "missed_steps": plant.get("missed_steps"), "watchdog_trips": plant.get("watchdog_trips"),
            "gc_collections": plant.get("gc_collections"),
            "plant_steps": plant.get("ticks"), "exit_codes": result.exit_codes, "realtime_setup": setups,
            "rss": {name: rss_summary(samples) for name, samples in sorted(memory.items())},
            "recorded_vs_published": recording,
            "_theta_jitter_samples_us": jitter_us, "_plant_histograms": plant.get("histograms", {}),
            "_seeker_histogram": seeker.get("theta_receive_jitter_bins"),
            "_machine_histograms": {cpu: m.get("histogram") for cpu, m in machine.items() if m.get("histogram")}}


def start_machine_probes(directory: str, period_us: float) -> dict:
    """One :mod:`.machine_probe` per CPU this process may use, each writing ``probe<cpu>.json``."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except AttributeError:
        return {}
    probes = {}
    for cpu in cpus:
        out = os.path.join(directory, f"probe{cpu}.json")
        probes[cpu] = (subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.benchmarks.machine_probe",
                                         "--cpu", str(cpu), "--period-us", f"{period_us:g}", "--out", out],
                                        start_new_session=True, env={**os.environ, PARENT_PID_ENV: str(os.getpid())},
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True), out)
    return probes


def stop_machine_probes(probes: dict) -> dict:
    """SIGTERM the probes; ``{cpu: what it measured}`` (or ``{"error": …}``)."""
    for proc, _ in probes.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    found = {}
    for cpu, (proc, out) in probes.items():
        try:
            _, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            err = "did not stop within 10 s"
        try:
            with open(out, encoding="utf-8") as fh:
                found[cpu] = json.load(fh)
        except (OSError, ValueError):
            found[cpu] = {"error": (err or "").strip() or f"no result (exit {proc.returncode})"}
    return found


def on_stalls(plant: dict, machine: dict, before_ns: int = 20_000_000) -> dict | None:
    """How many of the plant's late controls and stalls (the first ones it kept the times of) fell
    on a stall of the machine: a probe's wake-up, on either CPU, late by over its threshold and
    overlapping the ``before_ns`` (two periods) before the event. None without the result of a
    probe that ran at SCHED_FIFO (at normal priority its "stalls" include ordinary preemption)."""
    probed = [m for m in machine.values() if "stalls" in m and m.get("fifo_priority")]
    if "late_at_ns" not in plant or not probed:
        return None
    stalls = sorted((start, start + late) for m in probed for start, late in m["stalls"])

    def on_one(t_ns: int) -> bool:          # the stall overlaps [t − before_ns, t]
        return any(start <= t_ns and end >= t_ns - before_ns for start, end in stalls)

    late = plant["late_at_ns"]
    missed = [t for t, _ in plant.get("stalls_at") or []]
    return {"late": plant.get("late_controls", len(late)), "late_kept": len(late),
            "late_on_stalls": sum(map(on_one, late)),
            "plant_stalls": len(missed), "plant_stalls_on_stalls": sum(map(on_one, missed))}


#: x range of the histogram panels [us]; samples beyond it are counted in the last bin (and said so).
HISTOGRAM_RANGE_US = 5000.0


def write_histogram(path: str, rt: dict, width_us: float = 10.0) -> None:
    """PNG of the real-time distributions: log-scale counts, goal lines at 0.5 ms / 1 ms; 10 µs
    bins up to 5 ms, anything beyond in the last bin (the legend says how many)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    edges = np.arange(0.0, HISTOGRAM_RANGE_US + width_us, width_us)

    def counts_of(values, weights=None):
        values = np.asarray(values, dtype=float)
        beyond = int(np.sum(weights[values >= HISTOGRAM_RANGE_US]) if weights is not None
                     else np.sum(values >= HISTOGRAM_RANGE_US))
        clipped = np.minimum(values, HISTOGRAM_RANGE_US - width_us / 2)
        counts, _ = np.histogram(clipped, bins=edges, weights=weights)
        return counts, beyond

    def from_bins(entry):
        """Counts rebinned from the plant's sparse histogram (bin index -> count)."""
        if not entry or not entry.get("bins"):
            return None
        idx = np.array([int(i) for i in entry["bins"]])
        return counts_of((idx + 0.5) * entry["width_us"], np.array(list(entry["bins"].values()), dtype=float))

    def draw(ax, counts_beyond, label):
        if counts_beyond is None:
            return
        counts, beyond = counts_beyond
        ax.stairs(counts, edges, label=label + (f" ({beyond} beyond {HISTOGRAM_RANGE_US / 1000:g} ms)" if beyond else ""))

    hist = rt.get("_plant_histograms", {})
    fig, axes = plt.subplots(3, 1, figsize=(9, 10), constrained_layout=True)
    draw(axes[0], counts_of(rt["_theta_jitter_samples_us"]), "receive side (observer)")
    draw(axes[0], from_bins(rt.get("_seeker_histogram")), "at the seeker (its reader's reception stamps)")
    draw(axes[0], from_bins(hist.get("send_period_jitter_us")), "send side (plant)")
    axes[0].set_title("/theta period jitter |Δt − Ts|")
    draw(axes[1], from_bins(hist.get("tick_lateness_us")), "tick lateness vs t0 + k·Ts")
    for cpu, entry in sorted((rt.get("_machine_histograms") or {}).items()):
        priority = (rt.get("machine") or {}).get(cpu, {}).get("fifo_priority")
        where = f"SCHED_FIFO {priority}" if priority else "normal priority"
        draw(axes[1], from_bins(entry), f"machine: a sleeper at {where} on CPU {cpu}")
    axes[1].set_title("plant tick lateness against its absolute deadline; the machine's own wake-up lateness")
    draw(axes[2], from_bins(hist.get("control_latency_us")), "measurement published → u received")
    axes[2].set_title("control latency")
    for ax, goal in zip(axes, (GOALS_US["period_jitter"], GOALS_US["period_jitter"], GOALS_US["control_latency"])):
        ax.axvline(goal, color="red", linestyle="--", label=f"goal {goal / 1000:g} ms")
        ax.set_yscale("log")
        ax.set_xlim(0.0, HISTOGRAM_RANGE_US)
        ax.set_xlabel("µs")
        ax.set_ylabel("count (log)")
        ax.legend(loc="upper right")
    fig.suptitle(f"real time, {rt['seconds']:g} s, {rt['theta_messages']} θ msgs, recorder "
                 f"{'on' if rt['recorder'] else 'off'}; late controls {rt['late_controls']}, "
                 f"missed steps {rt['missed_steps']}")
    from ..io.plotting import save_figure

    try:
        save_figure(fig, path, dpi=100)
    finally:
        plt.close(fig)


def _check_realtime_arguments(args) -> dict:
    """Overrides from the real-time options, checked before anything runs (one line, exit 2)."""
    from ..cli.errors import CliError
    from ..cli.verbs._common import check_output
    from ..core.parameters import SPECS, check_value

    from ..cli.verbs._common import check_number

    check_number(args.realtime_seconds, "--realtime-seconds", 0.0, exclusive=True, maximum=1e7)
    check_number(args.lockstep_t_end, "--lockstep-t-end", 0.0, exclusive=True, maximum=1e7)
    check_number(args.pings, "--pings", 1, integer=True, maximum=1e9)
    check_output(args.histogram, "--histogram")
    check_output(args.json, "--json")
    overrides = {}
    if args.realtime_priority is not None:
        overrides["realtime.priority"] = check_value(SPECS["realtime.priority"], args.realtime_priority)
    if not (args.probe_period_us == 0 or 100 <= args.probe_period_us <= 1e6):
        raise CliError(f"--probe-period-us must be 0 (no probe) or in [100, 1e6], got {args.probe_period_us:g}")
    return overrides


def main(args) -> int:
    from ..io.parameter_files import default_config_path
    from ..ros.orchestration.graph import default_domain_id

    configs = args.config or [default_config_path()]
    realtime_overrides = _check_realtime_arguments(args)
    from ..io.parameter_files import load_config

    load_config(configs)                            # the files, before any work (one line, exit 2)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(default_domain_id()))
    started = time.monotonic()
    figures: dict = {"domain_id": int(env["ROS_DOMAIN_ID"]), "cpus": os.cpu_count(),
                     "load_average_at_start": os.getloadavg()[0]}
    if not args.realtime_only:
        _lockstep_and_ping_pong(args, configs, env, figures)
    print(f"bench graph: real-time run ({args.realtime_seconds:g} s, recorder "
          f"{'off' if args.no_record else 'on'}) ...", file=sys.stderr, flush=True)
    figures["realtime"] = realtime_run(configs, args.realtime_seconds, record=not args.no_record,
                                       overrides=realtime_overrides, probe_period_us=args.probe_period_us)
    figures["bench_wall_s"] = time.monotonic() - started
    _print(figures)
    if args.histogram:
        write_histogram(args.histogram, figures["realtime"])
        print(f"histogram: {args.histogram}", file=sys.stderr, flush=True)
    if args.json:
        from ..cli.verbs._common import write_json
        figures["realtime"] = {k: v for k, v in figures["realtime"].items() if not k.startswith("_")}
        write_json(args.json, figures)
    return 0


def _lockstep_and_ping_pong(args, configs, env, figures) -> None:
    print("bench graph: lockstep run ...", file=sys.stderr, flush=True)
    figures["lockstep"] = lockstep_run(configs, args.lockstep_t_end)
    figures["ping_pong"] = []
    try:
        import rclpy.experimental  # noqa: F401
        kinds = ["lean", "single", "events"]
    except ImportError:
        kinds = ["lean", "single"]
    figures["events_executor_available"] = "events" in kinds
    for kind in kinds:
        print(f"bench graph: ping-pong, echo on {kind} executor ...", file=sys.stderr, flush=True)
        figures["ping_pong"].append(ping_pong(kind, args.pings, env))
    # the floor of the real-time control latency: both sides at the controller's SCHED_FIFO priority
    print(f"bench graph: ping-pong at SCHED_FIFO {FLOOR_PRIORITY} ...", file=sys.stderr, flush=True)
    figures["ping_pong"].append(ping_pong("lean", args.pings, env, priority=FLOOR_PRIORITY))
    floor = figures["ping_pong"][0]["rtt_median_us"]
    figures["step_time_over_rtt"] = {name: None if not floor else v["step_time_us"] / floor
                                     for name, v in figures["lockstep"].items()}


def _fmt(value, unit="", digits=1):
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def _print(f: dict) -> None:
    rt = f["realtime"]
    if "lockstep" in f:
        from .lockstep import print_lines

        for line in print_lines(f["lockstep"], f["ping_pong"][0]["rtt_median_us"]):
            print(line)
        for pp in f["ping_pong"]:
            label = pp["executor"] + (f", SCHED_FIFO {pp['priority']}" if pp.get("priority") else "")
            print(f"ping-pong RTT (echo {label:6s}): median {_fmt(pp['rtt_median_us'], ' us')}, "
                  f"p99 {_fmt(pp['rtt_p99_us'], ' us')} over {pp['round_trips']} round trips [{pp['status']}; "
                  f"echo {pp['echo_process']}]")
        print("lockstep step / RTT   : " + ", ".join(f"{name} {_fmt(r, '', 2)}"
                                                    for name, r in f["step_time_over_rtt"].items()))
    _print_realtime(rt)
    print(f"({f['cpus']} cpus, load average {f['load_average_at_start']:.2f} at start; "
          f"bench took {f['bench_wall_s']:.0f} s)")


def _dist_line(d: dict | None) -> str:
    d = d or {}
    return ", ".join(f"{k} {_fmt(d.get(k), ' us')}" for k in ("p50", "p90", "p99", "p99.9", "max"))


def _print_realtime(rt: dict) -> None:
    print(f"real time ({rt['seconds']:g} s, recorder {'on' if rt['recorder'] else 'off'}, {rt['theta_messages']} θ msgs): "
          f"/theta {_fmt(rt['theta_rate_hz'], ' Hz', 2)}; stopped: {rt['reason']}, exit codes {rt['exit_codes']}")
    print(f"/theta period jitter, receive side : {_dist_line(rt['theta_period_jitter_us'])}")
    if rt.get("seeker_theta_jitter_us"):
        print(f"/theta period jitter, at the seeker: {_dist_line(rt['seeker_theta_jitter_us'])} "
              "(its reader's reception stamps)")
    print(f"/theta period jitter, send side    : {_dist_line(rt['send_period_jitter_us'])}")
    print(f"plant tick lateness vs t0 + k Ts   : {_dist_line(rt['tick_lateness_us'])}")
    print(f"control latency                    : {_dist_line(rt['control_latency_us'])}")
    if rt.get("controller_answer_us"):
        print(f"  of it, the controller's answer   : {_dist_line(rt['controller_answer_us'])} "
              "(measurement received → u published)")
    print(f"late controls {rt['late_controls']} of {rt['plant_steps']} steps, missed steps {rt['missed_steps']}, "
          f"watchdog trips {rt['watchdog_trips']}, plant GC collections at the safe point {rt['gc_collections']}")
    for cpu, m in sorted((rt.get("machine") or {}).items()):
        if "error" in m:
            print(f"machine probe, CPU {cpu}: {m['error']}")
            continue
        print(f"machine probe, CPU {cpu} ({', '.join(m['setup'][:2])}): wake-up lateness every "
              f"{m['period_us']:g} us {_dist_line(m['lateness_us'])}; {m['stall_count']} stalls > "
              f"{m['stall_us']:g} us; steal {_fmt(m['steal_ms'], ' ms', 0)}")
    found = rt.get("on_stalls")
    if found:
        kept = "" if found["late_kept"] == found["late"] else f" (the first {found['late_kept']} timed)"
        print(f"on a machine stall: {found['late_on_stalls']} of {found['late']} late controls{kept}, "
              f"{found['plant_stalls_on_stalls']} of the plant's {found['plant_stalls']} stalls "
              "(a probe's stall, either CPU, within the 20 ms before)")

    def mib(kib):
        return _fmt(None if kib is None else kib / 1024, " MiB")

    for name, m in (rt.get("rss") or {}).items():
        growth = m["growth_kib_per_min"]
        print(f"RSS {name:16s}: {mib(m['first_kib'])} -> {mib(m['last_kib'])} (max {mib(m['max_kib'])}; "
              f"{'n/a' if growth is None else f'{growth:+.1f}'} KiB/min fitted from {_fmt(m['fit_from_s'], ' s', 0)} on, "
              f"{m['n']} samples)")
    recording = rt.get("recorded_vs_published") or {}
    if recording:
        lost = {t: c for t, c in recording.items() if c["recorded"] != c["published"]}
        print("recorded / published: " + ", ".join(f"{t} {c['recorded']}/{c['published']}" for t, c in recording.items())
              + ("  [all recorded]" if not lost else f"  [DIFFERENT: {', '.join(lost)}]"))
    for node, lines in sorted((rt.get("realtime_setup") or {}).items()):
        print(f"configure_realtime ({node}): " + "; ".join(lines or []))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--echo":
        sys.exit(echo_main(sys.argv[2]))
    sys.exit("usage: python -m deadzone_es_ros.benchmarks.graph --echo single|events")
