"""Console-script entry points of the node executables (``plant``, ``controller``,
``extremum_seeker``, ``recorder``, and ``graph_container``, the first three in one process).

This module imports nothing heavy: until rclpy has installed its own handlers, SIGINT and
SIGTERM end the process quietly with status 0 (a signal during the second-long imports would
otherwise print a traceback). ``--help`` / ``-h`` before ``--ros-args`` prints the node's
parameters with their defaults and descriptions.
"""

from __future__ import annotations

import signal
import sys


def _launch(node: str, module: str) -> None:
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    own = sys.argv[1:sys.argv.index("--ros-args")] if "--ros-args" in sys.argv else sys.argv[1:]
    if "-h" in own or "--help" in own:
        if node == "recorder":
            from .nodes.recorder import HELP
            print(HELP)
        elif node == "graph_container":
            from .parameters import parameter_help
            print("graph_container: plant, controller and extremum_seeker composed in one process "
                  "(one executor).\n\nOptions (before --ros-args):\n"
                  "  --use-intra-process-comms  lockstep: messages between the nodes as Python objects "
                  "(no DDS between them)\n"
                  "  --record BAG               compose the recorder too, into this new bag directory\n"
                  "  --record-metadata FILE     the bag's run record (a JSON object)\n")
            print("\n\n".join(parameter_help(name) for name in ("plant", "controller", "extremum_seeker")))
        else:
            from .parameters import parameter_help
            print(parameter_help(node))
        sys.exit(0)
    from importlib import import_module

    try:
        status = import_module(module).main() or 0
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    exit_now(status)


def exit_now(status: int) -> None:
    """End the node process with ``status`` once its stop is done (report written, bag closed,
    DDS torn down or given up on), without interpreter finalization: that tears the remaining
    rclpy and Fast DDS objects down from the garbage collector, where no watchdog thread can
    run any more, and once kept a stopped controller alive for over 30 s after its orchestrator
    was SIGKILLed (CI)."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def plant() -> None:
    _launch("plant", "deadzone_es_ros.ros.nodes.plant")


def controller() -> None:
    _launch("controller", "deadzone_es_ros.ros.nodes.controller")


def extremum_seeker() -> None:
    _launch("extremum_seeker", "deadzone_es_ros.ros.nodes.extremum_seeker")


def recorder() -> None:
    _launch("recorder", "deadzone_es_ros.ros.nodes.recorder")


def graph_container() -> None:
    _launch("graph_container", "deadzone_es_ros.ros.container")
