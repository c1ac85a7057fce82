"""The life cycle of a node process: start-up, waiting for peers, exit statuses, signals.

:func:`run_node` is every node's ``main``: exit status 0 on SIGINT/SIGTERM (no traceback),
2 with one line on stderr for a bad parameter or a failed match, or the status of a
:class:`NodeExit` the node raises (3 = tilt limit). A node started by an orchestrator that sets
``DEADZONE_ES_PARENT_PID`` exits on its own when that process goes away, however it ended
(Linux ``PR_SET_PDEATHSIG``, and a check at start-up for a parent already gone).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import time
from typing import Any, Callable, Iterable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from ..core.errors import ConfigError
from .environment import REPORT_DIR_ENV, exit_with_parent
from .executor import make_executor
from .realtime import AnswerCollector, configure_node_realtime, proc_stat_fields



def write_report(node) -> None:
    """Write ``node.report()`` as JSON into ``$DEADZONE_ES_REPORT_DIR`` (if both exist)."""
    directory = os.environ.get(REPORT_DIR_ENV)
    report = getattr(node, "report", None)
    if not directory or report is None:
        return
    import json

    try:
        with open(os.path.join(directory, f"{node.get_name()}.report.json"), "w", encoding="utf-8") as fh:
            json.dump(report(), fh, sort_keys=True)
    except OSError as exc:
        print(f"{node.get_name()}: error: cannot write its report: {exc}", file=sys.stderr, flush=True)


class NodeExit(Exception):
    """Raised from a callback to end the process with ``status`` (e.g. 3 = tilt limit)."""

    def __init__(self, status: int, message: str = ""):
        super().__init__(message)
        self.status = status


def wait_until_matched(node: Node, executor, publishers: Iterable[tuple[Any, int]], timeout: float,
                       inputs: Iterable[tuple[Any, int]] = (), peers: dict | None = None) -> None:
    """Spin (parameters and services answer) until each publisher has matched at least its
    subscriber count (and each subscription in ``inputs`` its publisher count); a line every
    5 s says what is still missing. ``peers`` ({publisher: node names}) also requires those
    nodes, in this node's namespace, among the subscribers: a monitor started before the graph
    then cannot stand in for a graph node (lockstep, where the first message must reach it).

    Raises ``TimeoutError`` naming the topics still short after ``timeout`` seconds (0: never), or
    ExternalShutdownException when SIGINT/SIGTERM shut the context down during the wait.
    """
    publishers, inputs = list(publishers), list(inputs)
    start = time.monotonic()
    next_note = start + 5.0
    while True:
        if not node.context.ok():
            raise ExternalShutdownException()
        short = [(pub.topic_name, pub.get_subscription_count(), need, "subscribers") for pub, need in publishers
                 if pub.get_subscription_count() < need]
        short += [(sub.topic_name, sub.get_publisher_count(), need, "publishers") for sub, need in inputs
                  if sub.get_publisher_count() < need]
        for pub, names in (peers or {}).items():
            missing = set(names) - _subscriber_nodes(node, pub.topic_name)
            if missing:
                short.append((pub.topic_name, ", ".join(sorted(missing)), "", "as subscriber (not yet discovered)"))
        if not short:
            return
        detail = ", ".join(f"{topic} has {have}/{need} {kind}" if need != "" else f"{topic}: {have} {kind}"
                           for topic, have, need, kind in short)
        now = time.monotonic()
        if timeout and now - start > timeout:
            raise TimeoutError(f"{node.get_name()}: no match within match_timeout {timeout:g} s: {detail}")
        if now >= next_note:
            next_note = now + 5.0
            node.get_logger().info(f"waiting for peers ({now - start:.0f} s): {detail}")
        executor.spin_once(timeout_sec=0.02)


def _subscriber_nodes(node: Node, topic: str) -> set[str]:
    """Subscribers of ``topic``: by name for those in this node's namespace, and by full name
    (``/graph_observer``) for every one."""
    namespace = node.get_namespace()
    try:
        infos = node.get_subscriptions_info_by_topic(topic)
    except (TypeError, RuntimeError):        # an endpoint discovery knows only half of yet
        return set()
    names = {i.node_name for i in infos if i.node_namespace == namespace}
    return names | {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos}


def lockstep_peers(node: Node, publishers: Iterable[tuple[Any, Iterable[str]]]) -> dict:
    """``peers`` for :func:`wait_until_matched` in lockstep: each publisher's graph subscribers
    plus the observer nodes named by the ``observer_nodes`` parameter (every output)."""
    text = node.get_parameter("observer_nodes").value or ""
    observers = tuple(name.strip() for name in text.split(",") if name.strip())
    return {pub: tuple(subscribers) + observers for pub, subscribers in publishers if pub is not None}


def start_answer_collector(node, idle_s: float = 1.0) -> AnswerCollector | None:
    """Real time, for a node that answers an input (controller, seeker): its ``realtime.*``
    measures (:func:`configure_node_realtime`) and, with ``realtime.gc`` freeze, garbage
    collection after each answer instead of automatic (:class:`AnswerCollector`; a steady timer
    collects when no input came for ``idle_s``). The collector, or None with ``realtime.gc`` default."""
    from rclpy.clock import Clock, ClockType

    answers = node.config.parameters["realtime.gc"] == "freeze"
    configure_node_realtime(node, loop_gc="after each answer" if answers else "")
    if not answers:
        return None
    collector = AnswerCollector(idle_s)
    node.create_timer(idle_s, collector.idle, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return collector



def runtime_log(node: Node) -> Callable[[str, str], None]:
    """``log(level, line)`` for a ROS-free runtime (the plant loop, the seeker's pacing) through
    ``node``'s logger; level error, warning or else info (rclpy ties a severity to the calling
    line: one call per level)."""
    logger = node.get_logger()

    def log(level: str, line: str) -> None:
        if level == "error":
            logger.error(line)
        elif level == "warning":
            logger.warning(line)
        else:
            logger.info(line)
    return log

def process_age_s() -> float | None:
    """Seconds since this process started (Linux /proc, 10 ms resolution); None elsewhere."""
    fields = proc_stat_fields()
    try:
        start_ticks = int(fields[19])
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
    except (TypeError, OSError, ValueError, IndexError):
        return None
    return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))


def run_node(node_factory: Callable[[], Node], args=None, name: str = "node") -> int:
    """``main`` of a node process (see the module docstring)."""
    return run_nodes([node_factory], args, name)


def run_nodes(node_factories: Iterable[Callable[[], Node]], args=None, name: str = "node") -> int:
    """``main`` of a process running one node or several (composed, as a component container
    does): one context, one executor; the nodes are all created, then started in order (a start
    that waits for peers spins the executor, so the nodes created already answer), then spun
    together. A node that ends the process (NodeExit, a signal) ends them all; each one's
    ``finish`` and report run at exit."""
    status = 0
    node_factories = list(node_factories)
    nodes: list[Node] = []
    node = None
    started = False
    # A stuck node can be asked for its stacks (the orchestrator does before it SIGKILLs one).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    # rclpy.init chains its own handlers to these. Once it has, a SIGINT is rclpy's to handle (it
    # shuts the context down, which wakes the executor: ExternalShutdownException). Python's own
    # KeyboardInterrupt would land at any bytecode, even inside rclpy's conversion of a message
    # being taken, which pybind11 turns into a RuntimeError (seen in CI): so it is raised only
    # before rclpy is there to stop the node.
    rclpy_stops_it = False

    def on_sigint(signum, frame):
        if not rclpy_stops_it:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - a malformed --ros-args or params file: rcl says why
        print(f"{name}: error: {' '.join(str(exc).split())}", file=sys.stderr, flush=True)
        return 2
    rclpy_stops_it = True
    exit_with_parent()
    exit_deadline(rclpy.get_default_context(), name)
    try:
        for factory in node_factories:
            node = factory()
            nodes.append(node)
        if len(nodes) == 1:
            name = node.get_name()
        up = process_age_s()
        if up is not None:       # what a restart costs before discovery (bench restart reads it)
            nodes[0].get_logger().info(f"up {up:.2f} s after the process started (interpreter, imports, "
                                       "set-up); joining the graph")
        executor = make_executor(node.context)
        for each in nodes:
            executor.add_node(each)
        started = True
        for each in nodes:
            each.start(executor)
        executor.spin()
    except (ConfigError, TimeoutError) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr, flush=True)
        status = 2
    except NodeExit as exc:
        status = exc.status
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except Exception as exc:  # noqa: BLE001
        if not started:       # e.g. the LQG design failed for these parameters
            print(f"{name}: error: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            status = 2
        elif rclpy.ok(context=node.context):
            raise
        else:
            status = 0        # a publish racing the signal-triggered shutdown: still a clean stop
    finally:
        # Stopping is under way: from here on SIGINT is ignored (the stop deadline still bounds
        # the exit); a second Ctrl-C once killed the process by the signal (-2) in finish().
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for each in nodes:
            try:
                each.finish()
                write_report(each)
            except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - a clean stop stays one
                print(f"{each.get_name()}: error while stopping: {type(exc).__name__} {exc}",
                      file=sys.stderr, flush=True)
        teardown(nodes, name, status)
    return status


#: Seconds a node may take to stop once its context is shut down (a signal) before it exits anyway.
STOP_DEADLINE_S = 3.0


def exit_deadline(context, name: str, deadline_s: float = STOP_DEADLINE_S) -> None:
    """A node never hangs on its way out: once a signal has shut its context down, a watcher
    thread gives the stop ``deadline_s`` (below an orchestrator's 5 s grace) and then dumps every
    thread's stack into the log and exits 0. A stop that hangs is a bug to read in that log
    (seen twice in many hundreds of stops on a loaded host); a robot must not wait on it."""
    import threading

    def watch():
        while context.ok():
            time.sleep(0.1)
        time.sleep(deadline_s)
        print(f"{name}: still stopping {deadline_s:g} s after the shutdown signal; exiting (stacks follow)",
              file=sys.stderr, flush=True)
        faulthandler.dump_traceback(all_threads=True)
        os._exit(0)

    threading.Thread(target=watch, name="stop-deadline", daemon=True).start()


#: Seconds the DDS teardown (destroying the node, shutting rclpy down) may take at exit.
TEARDOWN_S = 2.0


def teardown(nodes: list[Node], name: str, status: int, timeout_s: float = TEARDOWN_S) -> None:
    """Destroy the node and shut rclpy down, but never hang the exit on it: Fast DDS has been
    seen blocking in ``destroy_node`` for seconds on a loaded host (a suite run, once in a few
    hundred stops). Past ``timeout_s`` the process exits with its status without it; the OS
    reclaims everything and peers drop the participant when its lease expires."""
    import threading

    def work():
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()

    worker = threading.Thread(target=work, name="dds-teardown", daemon=True)
    worker.start()
    worker.join(timeout_s)
    if worker.is_alive():
        print(f"{name}: DDS teardown did not finish within {timeout_s:g} s; exiting without it",
              file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(status)


def main_for(node_class, args=None) -> None:
    """Console-script entry: run the node and exit with its status."""
    sys.exit(run_node(node_class, args, node_class.NODE_NAME))
