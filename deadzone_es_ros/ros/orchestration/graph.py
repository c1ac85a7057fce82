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

The nodes never outlive this process (see :mod:`.processes`): ``stop()`` (also from ``with``,
from SIGTERM/SIGHUP turned into :class:`~.processes.Terminated`, and from a finalizer at
interpreter exit) SIGINTs each node's process group, then SIGKILLs after a grace period; if
this process is SIGKILLed the nodes get SIGTERM from the kernel (PR_SET_PDEATHSIG). Their PIDs
are in ``<log_dir>/pids.json``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from ...core.config import build_config
from ...core.topology import MODES, NODES, iter_edges, normalize_namespace, topics_for
from ...io.atomic_file import replaced_atomically
from ...io.parameter_files import load_parameter_files, parameter_file_text
from ..environment import INTRA_PROCESS_FLAG, PARENT_PID_ENV, RECORDER_PROGRESS_FILE, REPORT_DIR_ENV
from .observer import Observation, Observer
from .processes import PIDS_FILE, ProcessSet, Terminated  # noqa: F401 - re-exported

#: What the in-process observer subscribes to: ``all`` topics (it keeps every series: the tests,
#: runs without a recorder), or ``progress``: θ, δ̂ and J only, for the progress line and the
#: step count, while the recorder keeps the series (``deadzone-es run --record``). Each reader
#: costs every publisher one delivery per message: ``progress`` takes 6 of them off each step.
#: ``steps``: θ alone, for the step count and times (``deadzone-es bench graph``'s lockstep run).
OBSERVE = ("all", "progress", "steps")
#: The recorder's nice value in a real-time graph (lockstep: 0, the recorder is part of its pace).
RECORDER_NICE = 10
#: The node name of this process's observer (root namespace).
OBSERVER_NODE = "graph_observer"
#: The process that runs the three nodes when the graph is composed.
CONTAINER = "graph_container"
PROGRESS_TOPICS = ("/theta", "/delta_hat", "/cost")
#: An external plant (the robot) whose /theta stopped this long [s] is gone (tilt stop, crash):
#: ``run`` returns 'plant silent' (before its first θ: match_timeout, it starts once it sees its readers).
PLANT_SILENT_S = 5.0
#: What the observer watches for each ``observe`` but ``all`` (every topic).
OBSERVED_TOPICS = {"progress": PROGRESS_TOPICS, "steps": ("/theta",)}
#: The one parameter file every node of a graph is started with (in the log directory).
PARAMETER_FILE = "parameters.yaml"


class GraphError(RuntimeError):
    """The graph did not come up (or a node failed); the message carries the node logs' tails."""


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


def dds_profiles() -> str | None:
    """The package's Fast DDS profile (config/fastdds.xml: faster re-discovery of a restarted
    node), or None where it is not installed."""
    from ...core.errors import ConfigError
    from ...io.parameter_files import default_config_path

    try:
        return default_config_path("fastdds.xml")
    except ConfigError:
        return None


def default_domain_id() -> int:
    """ROS_DOMAIN_ID from the environment, else one derived from the pid (1–101)."""
    env = os.environ.get("ROS_DOMAIN_ID")
    if env and env.strip().isdigit():
        return int(env)
    return 1 + os.getpid() % 101


def tail(text: str, lines: int = 15) -> str:
    return "\n".join(text.splitlines()[-lines:])


@dataclass
class GraphResult:
    exit_codes: dict[str, int | None]
    logs: dict[str, str]
    killed: list[str]
    observed: Observation
    wall_time_s: float
    reports: dict = field(default_factory=dict)       # node -> its report() at exit
    extra: dict = field(default_factory=dict)


class Graph:
    """The node graph as a context manager: start, wait for matching, run, stop.

    ``param_files`` and ``overrides`` ({dotted name: value}) are merged as ``simulate`` merges
    them (later files win, overrides win over files) and given to every node as one resolved
    parameter file (:meth:`parameter_file`; a node ignores the names it does not declare).
    ``nodes``: the graph nodes this graph starts, a non-empty subset of
    :data:`~deadzone_es_ros.core.topology.NODES` (e.g. the seeker alone, fed by a test
    publisher); the others' topics are left to whoever publishes them.
    ``external_plant``: the plant is already running (a robot's driver, or a ``plant`` node
    started by hand: any node that publishes /measurement and /theta and subscribes /u in the
    namespace): real time only, ``nodes`` without ``plant``; :meth:`start` also waits for that
    plant, and :meth:`run` ends with 'plant silent' when its /theta stops for ``PLANT_SILENT_S``.
    ``observers`` defaults to 1 (this observer) + 1 with a recorder.
    """

    def __init__(self, param_files: Iterable[str], overrides: Mapping[str, Any] | None = None,
                 mode: str = "lockstep", domain_id: int | None = None, observers: int | None = None,
                 record_bag: str | None = None, log_dir: str | None = None, nodes: Iterable[str] = NODES,
                 match_timeout: float = 20.0, env: Mapping[str, str] | None = None,
                 run_metadata: Mapping[str, Any] | None = None, namespace: str = "/",
                 observe: str = "all", compose: bool = False, intra_process: bool = False,
                 external_plant: bool = False):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, not {mode!r}")
        if observe not in OBSERVE:
            raise ValueError(f"observe must be one of {', '.join(OBSERVE)}, not {observe!r}")
        if observe != "all" and not record_bag:
            raise ValueError(f"observe={observe!r} needs a recorder (record_bag): it keeps the series")
        self.observe = observe
        self.param_files = [os.path.abspath(p) for p in param_files]
        self.overrides = dict(overrides or {})
        self.mode = mode
        self.namespace = normalize_namespace(namespace)
        self.domain_id = default_domain_id() if domain_id is None else int(domain_id)
        self.record_bag = record_bag
        # The readers the nodes wait for beyond each other: the recorder, and this process's
        # observer when it watches every topic (a progress observer is not waited for: it counts
        # a publisher's samples by their sequence numbers, so the first ones it missed count too).
        own = 1 if observe == "all" else 0
        self._observers_given = observers is not None
        self.observers = (own + (1 if record_bag else 0)) if observers is None else int(observers)
        self.nodes = tuple(nodes)
        unknown = [n for n in self.nodes if n not in NODES]
        if not self.nodes or unknown or len(set(self.nodes)) != len(self.nodes):
            raise ValueError(f"nodes must be distinct graph nodes among {', '.join(NODES)}, not {self.nodes!r}")
        if external_plant and ("plant" in self.nodes or mode != "realtime"):
            raise ValueError("external_plant needs mode realtime and nodes without 'plant' (the robot keeps its pace)")
        self.external_plant = bool(external_plant)
        # compose: the three nodes in one process (graph_container, see ros/container.py).
        if compose and set(self.nodes) != set(NODES):
            raise ValueError("compose runs all three nodes in one process; nodes must be all of them")
        self.compose = bool(compose)
        # composed, lockstep: messages between the three nodes as Python objects (ros/intra_process.py)
        if intra_process and not (self.compose and mode == "lockstep"):
            raise ValueError("intra_process needs compose=True and mode lockstep")
        self.intra_process = bool(intra_process)
        # ... and then the recorder is composed too: it writes each message as it is published
        self.compose_recorder = self.intra_process and bool(record_bag)
        #: process name -> the graph nodes it runs
        self.node_processes = ({CONTAINER: self.nodes} if self.compose else {n: (n,) for n in self.nodes})
        self.match_timeout = float(match_timeout)
        self.log_dir = log_dir or tempfile.mkdtemp(prefix="deadzone-graph-")
        os.makedirs(self.log_dir, exist_ok=True)
        self.extra_env = dict(env or {})
        self.run_metadata = dict(run_metadata or {})
        params = load_parameter_files(self.param_files)
        params.update(self.overrides)
        self.config = build_config(params)
        self.parameters = self.config.parameters
        self.sample_time = self.config.sample_time
        self.steps = self.config.steps
        # Every child in its own session, stopped however this process ends (see .processes);
        # <log_dir>/pids.json records their PIDs.
        self._children = ProcessSet(self.log_dir)
        self.processes: dict[str, subprocess.Popen] = self._children.processes
        self.observer: _Observer | None = None
        self._started_at = None
        self._result: GraphResult | None = None

    # -- environment and commands ------------------------------------------------------------
    def environment(self) -> dict[str, str]:
        env = dict(os.environ)
        env.update(self.extra_env)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        profiles = dds_profiles()
        if profiles and "FASTRTPS_DEFAULT_PROFILES_FILE" not in env:
            env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profiles
        env["PYTHONUNBUFFERED"] = "1"
        env[PARENT_PID_ENV] = str(os.getpid())     # the nodes exit when this process is gone
        env[REPORT_DIR_ENV] = self.log_dir         # <node>.report.json at exit
        env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
        return env

    def command(self, node: str) -> list[str]:
        cmd = [find_executable(node)]
        if node == CONTAINER and self.intra_process:
            cmd.append(INTRA_PROCESS_FLAG)
        if node == CONTAINER and self.compose_recorder:
            path = os.path.join(self.log_dir, "recorder.metadata.json")
            with open(path, "w", encoding="utf-8") as fh:
                json.dump(self.recorder_metadata(), fh, default=str)
            cmd += ["--record", self.record_bag, "--record-metadata", path]
        cmd += ["--ros-args"] + self.namespace_arguments() + ["--params-file", self.parameter_file()]
        return cmd

    def node_parameters(self) -> dict[str, Any]:
        """Every parameter the nodes get: the resolved map of the parameter files and overrides
        (``self.config.parameters``, what ``simulate`` uses) with the graph's own settings
        (mode, observers, match timeout, observer names)."""
        return {**self.config.parameters, "mode": self.mode, "observers": self.observers,
                "match_timeout": self.match_timeout, "observer_nodes": ",".join(self.observer_nodes())}

    def parameter_file(self) -> str:
        """``<log_dir>/parameters.yaml``: :meth:`node_parameters` in one ``/**`` parameter file,
        the only parameter source of every node. Several ``--params-file`` and ``-p`` would not
        do: with two or more files rcl lets a file beat a later ``-p`` (issue 21 item 1), so
        ``run --config A --config B --t-end 40`` ran with B's t_end."""
        path = os.path.join(self.log_dir, PARAMETER_FILE)
        with replaced_atomically(path) as tmp, open(tmp, "w", encoding="utf-8") as handle:
            handle.write(parameter_file_text(self.node_parameters()))
        return path

    def observer_nodes(self) -> list[str]:
        """The observers every lockstep output waits for by name (so that a monitor started earlier
        cannot stand in for one): the recorder (in the graph's namespace) and, watching every
        topic, this process's observer (root namespace). Only with the default ``observers``."""
        if self._observers_given:
            return []
        names = ["recorder"] if self.record_bag else []
        if self.observe == "all":
            names.append(f"/{OBSERVER_NODE}")
        return names

    def namespace_arguments(self) -> list[str]:
        """``-r __ns:=NS`` for a graph outside the root namespace."""
        return [] if self.namespace == "/" else ["-r", f"__ns:={self.namespace}"]

    def recorder_metadata(self) -> dict:
        """The run record the recorder stores in the bag."""
        return {"mode": self.mode, "param_files": self.param_files, "overrides": self.overrides,
                "namespace": self.namespace, **self.run_metadata}

    def recorder_command(self) -> list[str]:
        meta = self.recorder_metadata()
        return [find_executable("recorder"), "--ros-args", *self.namespace_arguments(),
                "-p", f"bag_path:={self.record_bag}",
                "-p", f"use_sim_time:={'true' if self.mode == 'lockstep' else 'false'}",
                # real time: the recorder never takes the CPU from the loop (it catches up from its queues)
                "-p", f"nice:={RECORDER_NICE if self.mode == 'realtime' else 0}",
                "-p", f"run_metadata:={json.dumps(json.dumps(meta, default=str))}"]

    # -- life cycle ----------------------------------------------------------------------------
    def __enter__(self) -> "Graph":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._result is None:
            self.stop()

    def _spawn(self, name: str, cmd: list[str]) -> None:
        self._children.spawn(name, cmd, self.environment())

    def start(self) -> None:
        """Start the observer and the node processes, then wait until the graph is matched."""
        profiles = dds_profiles()
        if profiles:                          # this process's observer joins with the same discovery
            os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", profiles)
        self.observer = Observer(self.domain_id, self.mode, namespace=self.namespace,
                                 topics=OBSERVED_TOPICS.get(self.observe))
        try:
            if self.record_bag and not self.compose_recorder:
                self._spawn("recorder", self.recorder_command())
            for process in self.node_processes:
                self._spawn(process, self.command(process))
            self.wait_until_matched()
        except BaseException:
            self.stop()
            raise
        self._started_at = time.monotonic()

    def wait_for_recorder(self, stall_s: float = 15.0, timeout_s: float = 300.0) -> bool:
        """Before the nodes stop: wait until the recorder has received what the observer did on
        every topic. A recorder starved by a busy host lags at the transport level and gets the
        rest by reliable retransmission, which needs the publishers alive. Gives up when its
        count stalls for ``stall_s`` (or it exited); True when it caught up."""
        path = os.path.join(self.log_dir, RECORDER_PROGRESS_FILE)
        deadline = time.monotonic() + timeout_s
        last, changed = None, time.monotonic()
        target = self.published_counts()             # what was published by now (a running graph goes on)
        recorder = self.processes[CONTAINER if self.compose_recorder else "recorder"]
        while time.monotonic() < deadline and recorder.poll() is None:
            try:
                with open(path, encoding="utf-8") as fh:
                    progress = json.load(fh)
            except (OSError, ValueError):
                progress = {}
            if progress.get("failure"):                # its writing failed: nothing more is coming
                return False
            if progress and all(progress.get(topic, 0) >= count for topic, count in target.items() if topic in progress):
                return True
            if progress != last:
                last, changed = progress, time.monotonic()
            elif time.monotonic() - changed > stall_s:
                return False
            time.sleep(0.05)
        return False

    def published_counts(self) -> dict[str, int]:
        """Messages per topic the graph has published by now, as far as the observer knows: its
        own counts; with ``observe='progress'`` or ``'steps'`` the other topics from the step count (lockstep:
        one per step plus the topic's extras once all N steps are done; a step in progress may
        still lack its answers, so one less; real time: /measurement, which goes with /theta)."""
        if self.observe == "all":
            return dict(self.observer.counts)
        counts = {topic: self.count(topic) for topic in self.observer.topics}
        n = counts.get("/theta", 0)
        if self.mode == "lockstep":
            done = self.lockstep_done()
            for topic in topics_for(self.mode):
                if topic.name not in counts:
                    counts[topic.name] = n + topic.per_step_extra if done else max(0, n - 1)
        else:
            counts["/measurement"] = max(0, n - 1)
        return counts

    def restart(self, name: str, signum: int = signal.SIGKILL) -> None:
        """End node ``name`` with ``signum`` (a crash: SIGKILL by default) and start it again with
        the same command; its log goes on. What a robot's supervisor does."""
        if self.compose and (name != "recorder" or self.compose_recorder):
            raise ValueError(f"cannot restart {name} alone: the graph runs composed in one process")
        proc = self.processes[name]
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signum)
            except ProcessLookupError:
                pass
            proc.wait()
        self._spawn(name, self.recorder_command() if name == "recorder" else self.command(name))

    def expected_edges(self) -> dict[str, tuple[str, tuple[str, ...]]]:
        """topic -> (publisher, subscribers) among the nodes this graph runs."""
        return {topic.name: (publisher, subscribers)
                for topic, publisher, subscribers in iter_edges(self.mode, self.nodes)}

    def wait_until_matched(self) -> None:
        deadline = time.monotonic() + self.match_timeout
        edges = self.expected_edges()
        while True:
            if self._plant_ended_after_stepping():
                return            # it ran and has ended already (a tilt at step 0): run() says so
            self.raise_if_failed()
            missing = self.observer.missing_matches(edges) + self.missing_external_plant()
            if not missing:
                return
            if time.monotonic() > deadline:
                raise GraphError(f"graph not matched within {self.match_timeout:g} s (domain {self.domain_id}); "
                                 f"missing: {', '.join(missing)}\n{self.log_tails()}")
            time.sleep(0.05)

    def missing_external_plant(self) -> list[str]:
        """With ``external_plant``: what of the running plant discovery has not shown yet (a
        publisher of /measurement and of /theta, a subscriber of /u in the namespace)."""
        if not self.external_plant:
            return []
        node, resolved = self.observer.node, self.observer.resolved
        missing = [f"{topic}: a publisher (the running plant)" for topic in ("/measurement", "/theta")
                   if node.count_publishers(resolved[topic]) < 1]
        if node.count_subscribers(resolved["/u"]) < 1:
            missing.append("/u: a subscriber (the running plant)")
        return missing

    def _plant_ended_after_stepping(self) -> bool:
        """Whether the plant's process (alone) has exited after publishing θ (samples still queued
        counted). The plant steps only once its readers, the other nodes among them, are matched,
        so such a graph had matched even if this process's view of the graph had not caught up;
        any other exit while matching is a failure to start."""
        dead = self.exited()
        plant = [name for name, nodes in self.node_processes.items() if "plant" in nodes]
        if not dead or set(dead) != set(plant) or "/theta" not in self.observer.counts:
            return False
        self.observer.drain(timeout_s=1.0)
        return self.observer.published("/theta") > 0

    def exited(self) -> dict[str, int]:
        return {name: proc.poll() for name, proc in self.processes.items() if proc.poll() is not None}

    def raise_if_failed(self) -> None:
        dead = self.exited()
        if dead:
            codes = ", ".join(f"{n} exited {c}" for n, c in dead.items())
            raise GraphError(f"{codes}\n{self.log_tails(dead)}")

    def process_of(self, node: str) -> subprocess.Popen | None:
        """The process that runs graph node ``node`` (the container when composed)."""
        for process, nodes in self.node_processes.items():
            if node in nodes:
                return self.processes.get(process)
        return self.processes.get(node)

    def log_path(self, name: str) -> str:
        """The log file of process or node ``name`` (a composed one's is the container's)."""
        if self.compose and (name in self.nodes or (name == "recorder" and self.compose_recorder)):
            name = CONTAINER
        return os.path.join(self.log_dir, f"{name}.log")

    def log_text(self, name: str) -> str:
        try:
            with open(self.log_path(name), encoding="utf-8", errors="replace") as fh:
                return fh.read()
        except OSError:
            return ""

    def report(self, name: str) -> dict | None:
        """The JSON report node ``name`` wrote at exit (None if it wrote none)."""
        try:
            with open(os.path.join(self.log_dir, f"{name}.report.json"), encoding="utf-8") as fh:
                return json.load(fh)
        except (OSError, ValueError):
            return None

    def log_tails(self, names: Iterable[str] | None = None) -> str:
        names = list(names) if names is not None else list(self.processes)
        return "\n".join(f"--- {n} log (tail) ---\n{tail(self.log_text(n))}" for n in names)

    # -- running -------------------------------------------------------------------------------
    def sim_time(self) -> float:
        """Simulated time reached: steps seen on /theta × Ts."""
        return self.count("/theta") * self.sample_time

    def count(self, topic: str) -> int:
        """Messages of ``topic`` seen (``observe='all'``) or known published (``progress``, ``steps``)."""
        if self.observe == "all":
            return self.observer.count(topic)
        return self.observer.published(topic)

    def lockstep_done(self) -> bool:
        """All N steps observed: θ, the seeker's answer to the last θ, and u(N), δ(N)."""
        steps = self.steps
        watched = self.observer.topics
        return all(self.count(topic.name) >= steps + topic.per_step_extra
                   for topic in topics_for(self.mode) if topic.series and topic.name in watched)

    def run(self, sim_duration: float | None = None, wall_duration: float | None = None,
            until: Callable[[], bool] | None = None, timeout: float | None = None,
            progress: Callable[["Graph"], None] | None = None, progress_interval: float = 2.0,
            stall_s: float = 15.0, notice: Callable[[str], None] | None = None) -> str:
        """Block until the condition holds; returns why it returned.

        ``notice`` (default: a line on stderr) hears at once when a process that is not a graph
        node (the recorder) exits: the graph goes on, the user knows the recording stopped.

        Default: lockstep until the plant's ``t_end`` is fully observed, real time for
        ``t_end`` of wall time. Returns early: 'plant exited' if the plant stops (tilt limit),
        'plant silent' if an external plant's θ stops (:data:`PLANT_SILENT_S`; before its first θ,
        ``match_timeout``), 'stalled' if a lockstep graph delivered nothing for ``stall_s``, 'timeout'.
        """
        start = time.monotonic()
        if until is None:
            if sim_duration is not None:
                target = int(round(sim_duration / self.sample_time))
                until = lambda: self.count("/theta") >= target  # noqa: E731
            elif wall_duration is not None:
                until = lambda: time.monotonic() - start >= wall_duration  # noqa: E731
            elif self.mode == "lockstep":
                until = self.lockstep_done
            else:
                wall = self.steps * self.sample_time
                until = lambda: time.monotonic() - start >= wall  # noqa: E731
        last_progress = start
        last_total, last_change = -1, start
        told = {name for name, proc in self.processes.items() if proc.poll() is not None}
        last_theta, theta_since = -1, start
        say = notice or (lambda text: print(text, file=sys.stderr, flush=True))
        while True:
            if until():
                return "done"
            for name, proc in self.processes.items():
                if name not in self.node_processes and name not in told and proc.poll() is not None:
                    told.add(name)
                    last = tail(self.log_text(name), 1).strip()
                    say(f"{name} exited {proc.returncode}, the graph goes on" + (f": {last}" if last else ""))
            total = sum(self.observer.counts.values())
            if total != last_total:
                last_total, last_change = total, time.monotonic()
            elif self.mode == "lockstep" and time.monotonic() - last_change > stall_s:
                return "stalled"
            plant = self.process_of("plant")
            if plant is not None and plant.poll() is not None:
                time.sleep(0.3)    # let the last messages arrive
                return "plant exited"
            if self.external_plant:
                theta = self.count("/theta")
                if theta != last_theta:
                    last_theta, theta_since = theta, time.monotonic()
                elif time.monotonic() - theta_since > (PLANT_SILENT_S if theta > 0 else self.match_timeout):
                    return "plant silent"
            now = time.monotonic()
            if timeout is not None and now - start > timeout:
                return "timeout"
            if progress is not None and now - last_progress >= progress_interval:
                last_progress = now
                progress(self)
            time.sleep(0.02)

    def stop(self, grace_s: float = 5.0) -> GraphResult:
        """SIGINT every process group, wait up to ``grace_s`` (then SIGKILL); collect everything.

        Also called, in effect, when this process ends otherwise: see :mod:`.processes`."""
        if self._result is not None:
            return self._result
        try:
            if self.observer and self.mode == "lockstep":
                self.observer.drain()          # an idle lockstep graph: take what is still queued
            if self.observer and ("recorder" in self.processes or self.compose_recorder):
                # its publishers alive until it has everything (composed: the last answers of the
                # loop, u(N) and δ(N), written before the stop signal can cut them off)
                self.wait_for_recorder()
        finally:
            killed = self._children.stop(grace_s, last=("recorder",))   # even if a signal interrupted the drain
        if self.observer:
            self.observer.drain(timeout_s=2.0)
        no_stamps = np.zeros(0, np.int64)
        observed = self.observer.snapshot() if self.observer else Observation({}, {}, {}, no_stamps, no_stamps, {}, None)
        if self.observer:
            self.observer.close()
        wall = time.monotonic() - self._started_at if self._started_at else 0.0
        exit_codes = {n: p.returncode for n, p in self.processes.items()}
        if self.compose and CONTAINER in exit_codes:     # each node has its process's status
            code = exit_codes.pop(CONTAINER)
            exit_codes.update({n: code for n in self.nodes})
            if self.compose_recorder:                    # ... the recorder too, or 1 if its writing failed
                report = self.report("recorder") or {}
                exit_codes["recorder"] = 1 if report.get("failure") else code
        names = (*self.processes, *self.nodes, *(("recorder",) if self.compose_recorder else ()))
        self._result = GraphResult(
            exit_codes=exit_codes,
            logs={n: self.log_text(n) for n in names}, killed=killed, observed=observed,
            wall_time_s=wall, reports={n: r for n in names if (r := self.report(n)) is not None})
        return self._result
