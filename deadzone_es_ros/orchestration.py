"""Launch-free orchestration of the three-node graph (no ros2 CLI, no launch files).

:class:`Graph` starts ``plant``, ``controller`` and ``extremum_seeker`` (and optionally the
``recorder``) from their real console scripts, each in its own session with an isolated
``ROS_DOMAIN_ID`` and localhost-only discovery, and watches every topic with an in-process
observer node that keeps the Float64 series. ROS-free at import time: rclpy is imported
when a graph starts.

    with Graph(["config/physical.yaml"], {"simulation.t_end": 5.0}) as graph:
        graph.run()                     # lockstep: until the plant's t_end
        result = graph.stop()
    result.observed.series("theta")     # θ(0..N-1), bit-identical to simulate()
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from .bag import GRAPH_TOPICS, cdr_float64, clock_stamp_ns
from .config import load_parameter_files

NODES = ("plant", "controller", "extremum_seeker")

#: topic -> (publisher node, subscriber nodes of the graph)
_ENDPOINTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "/clock": ("plant", ("controller", "extremum_seeker")),
    "/measurement": ("plant", ("controller",)),
    "/theta": ("plant", ("extremum_seeker",)),
    "/u": ("controller", ("plant",)),
    "/delta": ("extremum_seeker", ("controller",)),
    "/delta_hat": ("extremum_seeker", ()),
    "/cost": ("extremum_seeker", ()),
    "/gradient": ("extremum_seeker", ()),
}
#: topic -> (message type "pkg/msg/Name" from bag.GRAPH_TOPICS, publisher node, subscriber nodes)
TOPICS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    topic: (GRAPH_TOPICS[topic], publisher, subscribers) for topic, (publisher, subscribers) in _ENDPOINTS.items()}
#: Float64 topic -> series name kept by the observer.
SERIES = {"/theta": "theta", "/u": "u", "/delta": "delta", "/delta_hat": "delta_hat", "/cost": "cost",
          "/gradient": "gradient"}


class GraphError(RuntimeError):
    """The graph did not come up (or a node failed); the message carries the node logs' tails."""


def yaml_literal(value: Any) -> str:
    """A ``-p name:=value`` literal that rcl's YAML 1.1 parser reads back with the right type."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan")
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:      # 1e-05 is a string in YAML 1.1
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_literal(v) for v in value) + "]"
    return json.dumps(str(value))     # a quoted string: 'on', 'no', 'y' stay strings


def find_executable(name: str) -> str:
    """The console script ``name`` next to ``sys.executable`` (the venv's bin), else on PATH."""
    local = os.path.join(os.path.dirname(sys.executable), name)
    if os.path.isfile(local) and os.access(local, os.X_OK):
        return local
    found = shutil.which(name)
    if not found:
        raise GraphError(f"executable '{name}' not found next to {sys.executable} nor on PATH "
                         "(is the package installed: pip install -e .?)")
    return found


def default_domain_id() -> int:
    """ROS_DOMAIN_ID from the environment, else one derived from the pid (1–101)."""
    env = os.environ.get("ROS_DOMAIN_ID")
    if env and env.strip().isdigit():
        return int(env)
    return 1 + os.getpid() % 101


def tail(text: str, lines: int = 15) -> str:
    return "\n".join(text.splitlines()[-lines:])


@dataclass
class Observation:
    """What the observer received: per-topic counts and receive times, Float64 series."""

    counts: dict[str, int]
    receive_times: dict[str, np.ndarray]         # monotonic seconds per message
    values: dict[str, np.ndarray]                # series name -> values in arrival order
    measurement_stamps_ns: np.ndarray            # header.stamp [ns] of each /measurement
    sequence_gaps: dict[str, int]
    last_clock_s: float | None
    sim_receipts: dict[str, tuple[int, float, float]] = field(default_factory=dict)
    # topic -> (messages received once /clock ran, sim time of the first, of the last) [lockstep]

    def wall_time_s(self, topic: str = "/theta") -> float | None:
        """Wall-clock span from the first to the last ``topic`` sample received (the run's
        ``wall_time_s``; the recorder stores the same span of /theta in the bag)."""
        times = self.receive_times.get(topic)
        if times is None or len(times) < 2:
            return None
        return float(times[-1] - times[0])

    def series(self, name: str) -> np.ndarray:
        return self.values[name]

    def rate_hz(self, topic: str, sim_time: bool = False,
                window: tuple[float, float] | None = None) -> float | None:
        """Messages per second over the receive span: in simulated time (``sim_time``: the
        observer's /clock at each receipt, lockstep) or wall time (only the messages received
        inside ``window`` = (t0, t1) monotonic seconds, if given)."""
        if sim_time:
            n, first, last = self.sim_receipts.get(topic, (0, 0.0, 0.0))
            return (n - 1) / (last - first) if n >= 2 and last > first else None
        times = self.receive_times.get(topic)
        if times is not None and window is not None:
            times = times[(times >= window[0]) & (times <= window[1])]
        if times is None or len(times) < 2 or times[-1] <= times[0]:
            return None
        return (len(times) - 1) / (times[-1] - times[0])


@dataclass
class GraphResult:
    exit_codes: dict[str, int | None]
    logs: dict[str, str]
    killed: list[str]
    observed: Observation
    wall_time_s: float
    extra: dict = field(default_factory=dict)


class _Observer:
    """In-process rclpy node subscribed to every graph topic (its own context and domain).

    Subscriptions take the serialized bytes (``raw=True``) and the callbacks only unpack the
    one double / stamp they keep and append to lists: the observer shares the 2 cores with
    the graph it measures, so it must cost as little per message as possible.
    """

    def __init__(self, domain_id: int, mode: str, qos_depth: int = 100000):
        # This process joins DDS too: loopback discovery before rclpy is first imported.
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        import rclpy
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from .nodes._common import LeanExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=_no_signals())
        self.node = rclpy.create_node("graph_observer", context=self.context,
                                      start_parameter_services=False)
        # Deep reader history so a busy test process never drops a sample of a fast lockstep run;
        # /clock too is RELIABLE (the plant's /clock writer is reliable): every tick is observed.
        deep = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                          depth=qos_depth, durability=DurabilityPolicy.VOLATILE)
        self.lock = threading.Lock()
        self.counts = {topic: 0 for topic in TOPICS}
        self.times: dict[str, list[float]] = {topic: [] for topic in TOPICS}
        self.values: dict[str, list[float]] = {name: [] for name in SERIES.values()}
        self.stamps: list[int] = []
        self.gaps = {topic: 0 for topic in TOPICS}
        self._last_seq: dict[str, int] = {}
        self.last_clock_s = None
        self.sim_receipts: dict[str, list] = {}      # topic -> [n, first sim s, last sim s]
        self.subscriptions = {}
        for topic, name in SERIES.items():
            self.subscriptions[topic] = self.node.create_subscription(
                Float64, topic, self._callback(topic, self.values[name], cdr_float64), deep, raw=True)
        self.subscriptions["/measurement"] = self.node.create_subscription(
            JointState, "/measurement", self._callback("/measurement", self.stamps, clock_stamp_ns), deep,
            raw=True)
        if mode == "lockstep":
            self.subscriptions["/clock"] = self.node.create_subscription(
                Clock, "/clock", self._on_clock, deep, raw=True)
        self.executor = LeanExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="graph-observer", daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception as exc:  # noqa: BLE001 - context shut down by close(), else reported
            if self.context.ok():
                print(f"graph observer: spin failed: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                import traceback
                traceback.print_exc()

    def _register(self, topic: str, info) -> None:
        self.counts[topic] += 1
        self.times[topic].append(time.monotonic())
        seq = info.get("publication_sequence_number") if info else None
        if seq:
            last = self._last_seq.get(topic)
            if last is not None and seq != last + 1:
                self.gaps[topic] += 1
            self._last_seq[topic] = seq

    def _callback(self, topic: str, kept: list, decode: Callable[[bytes], Any]):
        """Count one message of ``topic`` and append ``decode(bytes)`` to ``kept``."""
        counts, times, last_seq, lock, now = self.counts, self.times[topic], self._last_seq, self.lock, time.monotonic
        append = kept.append

        sim = self.sim_receipts

        def callback(data, info):
            seq = info.get("publication_sequence_number")
            with lock:
                counts[topic] += 1
                times.append(now())
                append(decode(data))
                clock = self.last_clock_s
                if clock is not None:
                    entry = sim.get(topic)
                    if entry is None:
                        sim[topic] = [1, clock, clock]
                    else:
                        entry[0] += 1
                        entry[2] = clock
                if seq:
                    last = last_seq.get(topic)
                    if last is not None and seq != last + 1:
                        self.gaps[topic] += 1
                    last_seq[topic] = seq
        return callback

    def _on_clock(self, data, info):
        with self.lock:
            self._register("/clock", info)
            clock = self.last_clock_s = clock_stamp_ns(data) * 1e-9
            entry = self.sim_receipts.get("/clock")
            if entry is None:
                self.sim_receipts["/clock"] = [1, clock, clock]
            else:
                entry[0] += 1
                entry[2] = clock

    def count(self, topic: str) -> int:
        return self.counts[topic]

    def drain(self, quiet_s: float = 0.25, timeout_s: float = 5.0) -> None:
        """Wait until no message arrived for ``quiet_s`` (at most ``timeout_s``): the samples
        already in the readers' queues are counted before a snapshot."""
        deadline = time.monotonic() + timeout_s
        last, quiet_since = None, time.monotonic()
        while time.monotonic() < deadline:
            total = sum(self.counts.values())
            if total != last:
                last, quiet_since = total, time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                return
            time.sleep(0.02)

    def latest(self, name: str) -> float | None:
        values = self.values[name]
        return values[-1] if values else None

    def missing_matches(self, expected: Mapping[str, tuple[str, tuple[str, ...]]]) -> list[str]:
        """Graph edges not yet discovered (publisher or subscriber node missing, observer unmatched)."""
        missing = []
        for topic, (publisher, subscribers) in expected.items():
            pubs = {info.node_name for info in self.node.get_publishers_info_by_topic(topic)}
            subs = {info.node_name for info in self.node.get_subscriptions_info_by_topic(topic)}
            if publisher and publisher not in pubs:
                missing.append(f"{topic}: publisher {publisher}")
            for sub in subscribers:
                if sub not in subs:
                    missing.append(f"{topic}: subscriber {sub}")
            if publisher and topic in self.subscriptions and self.subscriptions[topic].get_publisher_count() < 1:
                missing.append(f"{topic}: observer not matched")
        return missing

    def snapshot(self) -> Observation:
        with self.lock:
            return Observation(
                counts=dict(self.counts),
                receive_times={t: np.asarray(v, dtype=float) for t, v in self.times.items()},
                values={n: np.asarray(v, dtype=float) for n, v in self.values.items()},
                measurement_stamps_ns=np.asarray(self.stamps, dtype=np.int64),
                sequence_gaps=dict(self.gaps), last_clock_s=self.last_clock_s,
                sim_receipts={t: tuple(v) for t, v in self.sim_receipts.items()})

    def close(self):
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        self._thread.join(timeout=2.0)     # the spin thread is out of its wait before entities go
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _no_signals():
    from rclpy.signals import SignalHandlerOptions
    return SignalHandlerOptions.NO


class Graph:
    """The node graph as a context manager: start, wait for matching, run, stop.

    ``overrides`` ({dotted name: value}) go to every node as ``-p name:=value`` (a node
    ignores the ones it does not declare). ``nodes`` may be a subset (e.g. the seeker alone,
    fed by a test publisher). ``observers`` defaults to 1 (this observer) + 1 with a recorder.
    """

    def __init__(self, param_files: Iterable[str], overrides: Mapping[str, Any] | None = None,
                 mode: str = "lockstep", domain_id: int | None = None, observers: int | None = None,
                 record_bag: str | None = None, log_dir: str | None = None, nodes: Iterable[str] = NODES,
                 match_timeout: float = 20.0, env: Mapping[str, str] | None = None,
                 run_metadata: Mapping[str, Any] | None = None):
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime', not {mode!r}")
        self.param_files = [os.path.abspath(p) for p in param_files]
        self.overrides = dict(overrides or {})
        self.mode = mode
        self.domain_id = default_domain_id() if domain_id is None else int(domain_id)
        self.record_bag = record_bag
        self.observers = (1 + (1 if record_bag else 0)) if observers is None else int(observers)
        self.nodes = tuple(nodes)
        self.match_timeout = float(match_timeout)
        self.log_dir = log_dir or tempfile.mkdtemp(prefix="deadzone-graph-")
        os.makedirs(self.log_dir, exist_ok=True)
        self.extra_env = dict(env or {})
        self.run_metadata = dict(run_metadata or {})
        params = load_parameter_files(self.param_files)
        params.update(self.overrides)
        self.parameters = params
        self.sample_time = float(params["sample_time"])
        self.steps = int(round(float(params["simulation.t_end"]) / self.sample_time))
        self.processes: dict[str, subprocess.Popen] = {}
        self._log_files: dict[str, Any] = {}
        self.observer: _Observer | None = None
        self._started_at = None
        self._result: GraphResult | None = None

    # -- environment and commands ------------------------------------------------------------
    def environment(self) -> dict[str, str]:
        env = dict(os.environ)
        env.update(self.extra_env)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env["PYTHONUNBUFFERED"] = "1"
        env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
        return env

    def command(self, node: str) -> list[str]:
        cmd = [find_executable(node), "--ros-args"]
        for path in self.param_files:
            cmd += ["--params-file", path]
        sim = self.mode == "lockstep"
        node_params = {"mode": self.mode, "observers": self.observers, "match_timeout": self.match_timeout}
        if node != "plant":
            node_params["use_sim_time"] = sim
        for name, value in {**self.overrides, **node_params}.items():
            cmd += ["-p", f"{name}:={yaml_literal(value)}"]
        return cmd

    def recorder_command(self) -> list[str]:
        meta = {"mode": self.mode, "param_files": self.param_files, "overrides": self.overrides,
                **self.run_metadata}
        return [find_executable("recorder"), "--ros-args", "-p", f"bag_path:={self.record_bag}",
                "-p", f"use_sim_time:={'true' if self.mode == 'lockstep' else 'false'}",
                "-p", f"run_metadata:={json.dumps(json.dumps(meta, default=str))}"]

    # -- life cycle ----------------------------------------------------------------------------
    def __enter__(self) -> "Graph":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._result is None:
            self.stop()

    def _spawn(self, name: str, cmd: list[str]) -> None:
        log = open(os.path.join(self.log_dir, f"{name}.log"), "w", encoding="utf-8")
        self._log_files[name] = log
        self.processes[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                                stdin=subprocess.DEVNULL, env=self.environment(),
                                                start_new_session=True)

    def start(self) -> None:
        """Start the observer and the node processes, then wait until the graph is matched."""
        self.observer = _Observer(self.domain_id, self.mode)
        try:
            if self.record_bag:
                self._spawn("recorder", self.recorder_command())
            for node in self.nodes:
                self._spawn(node, self.command(node))
            self.wait_until_matched()
        except BaseException:
            self.stop()
            raise
        self._started_at = time.monotonic()

    def expected_edges(self) -> dict[str, tuple[str, tuple[str, ...]]]:
        edges = {}
        for topic, (_, publisher, subscribers) in TOPICS.items():
            if topic == "/clock" and self.mode != "lockstep":
                continue
            edges[topic] = (publisher if publisher in self.nodes else "",
                            tuple(s for s in subscribers if s in self.nodes))
        return edges

    def wait_until_matched(self) -> None:
        deadline = time.monotonic() + self.match_timeout
        edges = self.expected_edges()
        while True:
            self.raise_if_failed()
            missing = self.observer.missing_matches(edges)
            if not missing:
                return
            if time.monotonic() > deadline:
                raise GraphError(f"graph not matched within {self.match_timeout:g} s (domain {self.domain_id}); "
                                 f"missing: {', '.join(missing)}\n{self.log_tails()}")
            time.sleep(0.05)

    def exited(self) -> dict[str, int]:
        return {name: proc.poll() for name, proc in self.processes.items() if proc.poll() is not None}

    def raise_if_failed(self) -> None:
        dead = self.exited()
        if dead:
            codes = ", ".join(f"{n} exited {c}" for n, c in dead.items())
            raise GraphError(f"{codes}\n{self.log_tails(dead)}")

    def log_text(self, name: str) -> str:
        try:
            with open(os.path.join(self.log_dir, f"{name}.log"), encoding="utf-8", errors="replace") as fh:
                return fh.read()
        except OSError:
            return ""

    def log_tails(self, names: Iterable[str] | None = None) -> str:
        names = list(names) if names is not None else list(self.processes)
        return "\n".join(f"--- {n} log (tail) ---\n{tail(self.log_text(n))}" for n in names)

    # -- running -------------------------------------------------------------------------------
    def sim_time(self) -> float:
        """Simulated time reached: steps seen on /theta × Ts."""
        return self.observer.count("/theta") * self.sample_time

    def lockstep_done(self) -> bool:
        """All N steps observed: θ, the seeker's answer to the last θ, and u(N), δ(N)."""
        steps = self.steps
        return (all(self.observer.count(t) >= steps for t in ("/theta", "/delta_hat", "/cost", "/gradient"))
                and all(self.observer.count(t) >= steps + 1 for t in ("/u", "/delta")))

    def run(self, sim_duration: float | None = None, wall_duration: float | None = None,
            until: Callable[[], bool] | None = None, timeout: float | None = None,
            progress: Callable[["Graph"], None] | None = None, progress_interval: float = 2.0,
            stall_s: float = 15.0) -> str:
        """Block until the condition holds; returns why it returned.

        Default: lockstep until the plant's ``t_end`` is fully observed, real time for
        ``t_end`` of wall time. Returns early: 'plant exited' if the plant stops (tilt limit),
        'stalled' if a lockstep graph delivered nothing for ``stall_s``, 'timeout'.
        """
        start = time.monotonic()
        if until is None:
            if sim_duration is not None:
                target = int(round(sim_duration / self.sample_time))
                until = lambda: self.observer.count("/theta") >= target  # noqa: E731
            elif wall_duration is not None:
                until = lambda: time.monotonic() - start >= wall_duration  # noqa: E731
            elif self.mode == "lockstep":
                until = self.lockstep_done
            else:
                wall = self.steps * self.sample_time
                until = lambda: time.monotonic() - start >= wall  # noqa: E731
        last_progress = start
        last_total, last_change = -1, start
        while True:
            if until():
                return "done"
            total = sum(self.observer.counts.values())
            if total != last_total:
                last_total, last_change = total, time.monotonic()
            elif self.mode == "lockstep" and time.monotonic() - last_change > stall_s:
                return "stalled"
            if "plant" in self.processes and self.processes["plant"].poll() is not None:
                time.sleep(0.3)    # let the last messages arrive
                return "plant exited"
            now = time.monotonic()
            if timeout is not None and now - start > timeout:
                return "timeout"
            if progress is not None and now - last_progress >= progress_interval:
                last_progress = now
                progress(self)
            time.sleep(0.02)

    def stop(self, grace_s: float = 5.0) -> GraphResult:
        """SIGINT every process group, wait up to ``grace_s`` (then SIGKILL); collect everything."""
        if self._result is not None:
            return self._result
        if self.observer and self.mode == "lockstep":
            self.observer.drain()              # an idle lockstep graph: take what is still queued
        for proc in self.processes.values():
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        killed = []
        for name, proc in self.processes.items():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                killed.append(name)
                try:
                    os.killpg(proc.pid, signal.SIGUSR1)     # faulthandler: its stacks go to its log
                    time.sleep(0.5)
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()
        for log in self._log_files.values():
            log.close()
        if self.observer:
            self.observer.drain(timeout_s=2.0)
        observed = self.observer.snapshot() if self.observer else Observation({}, {}, {}, np.zeros(0, np.int64), {}, None)
        if self.observer:
            self.observer.close()
        wall = time.monotonic() - self._started_at if self._started_at else 0.0
        self._result = GraphResult(
            exit_codes={n: p.returncode for n, p in self.processes.items()},
            logs={n: self.log_text(n) for n in self.processes}, killed=killed, observed=observed,
            wall_time_s=wall)
        return self._result
