"""``graph_container``: the three graph nodes composed in one process, as a component container
does — still three rclpy nodes (``plant``, ``controller``, ``extremum_seeker``, with their own
names, parameters, services and reports), on one context and one executor.

Messages between them then take Fast DDS's intra-process path (no transport, no wake-up of
another process), which is what makes a lockstep step cost a few hundred microseconds instead of
three inter-process hops (``deadzone-es bench graph`` measures both side by side). Same step
objects, same order: a composed lockstep run is bit-identical to the separate processes and to
``simulate``. What a process boundary gives is lost: a crash or a stall of one node stops all
three, and one node cannot be restarted alone — a robot deployment runs them separately.

    ros2 run deadzone_es_ros graph_container --ros-args --params-file config/physical.yaml

``--use-intra-process-comms`` (before ``--ros-args``; lockstep only) passes messages between the
three nodes as Python objects instead (:mod:`.intra_process`, as rclcpp's intra-process
manager does): no deserialisation and no executor wake-up per hop; each publication still goes
to DDS for outside subscribers. ``--record BAG`` composes the recorder too
(``--record-metadata FILE``: its run record, a JSON object); with intra-process comms it writes
each message as it is published, without a DDS delivery.
"""

from __future__ import annotations

import argparse
import json
import sys

from rclpy.utilities import remove_ros_args

from .intra_process import FLAG, IntraProcessBus
from .lifecycle import run_nodes
from .nodes.controller import ControllerNode
from .nodes.extremum_seeker import ExtremumSeekerNode
from .nodes.plant import PlantNode

NAME = "graph_container"
#: The nodes it composes, in start order (the plant first: it owns the loop's clock).
COMPOSED = (PlantNode, ControllerNode, ExtremumSeekerNode)


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message):            # argparse's usage + error: one line instead
        _refuse(message)


def _refuse(problem: str) -> None:
    print(f"{NAME}: error: {problem} (options: {FLAG}, --record BAG, --record-metadata FILE; "
          "ROS arguments go after --ros-args)", file=sys.stderr, flush=True)
    sys.exit(2)


def parse_options(argv: list[str]) -> argparse.Namespace:
    """The container's own options (``argv`` without the program; before ``--ros-args``); a bad
    one, or bad ROS arguments: one line, exit 2."""
    from .executor import RCLError

    try:
        argv = remove_ros_args(argv)
    except RCLError as exc:              # e.g. --params-file with no file: rcl says why
        _refuse(f"bad ROS arguments: {' '.join(str(exc).split())}")
    parser = _OneLineParser(prog=NAME, add_help=False)
    parser.add_argument(FLAG, dest="intra_process", action="store_true")
    parser.add_argument("--record", metavar="BAG")
    parser.add_argument("--record-metadata", metavar="FILE")
    options, unknown = parser.parse_known_args(argv[1:])
    problem = (f"unknown argument(s) {' '.join(unknown)}" if unknown else
               "--record-metadata needs --record" if options.record_metadata and not options.record else "")
    if not problem and options.record_metadata:
        try:
            with open(options.record_metadata, encoding="utf-8") as fh:
                options.metadata = json.load(fh)
        except (OSError, ValueError) as exc:
            problem = f"--record-metadata {options.record_metadata}: {exc}"
        else:
            if not isinstance(options.metadata, dict):
                problem = f"--record-metadata {options.record_metadata}: not a JSON object"
    else:
        options.metadata = None
    if problem:
        _refuse(problem)
    return options


def main(args=None) -> None:
    options = parse_options(list(sys.argv if args is None else args))
    bus = IntraProcessBus(tuple(node.NODE_NAME for node in COMPOSED)) if options.intra_process else None
    made = {}

    def factory(node_class):
        def make():
            node = node_class(intra_process=bus)
            made[node_class.NODE_NAME] = node
            return node
        return make

    factories = [factory(node) for node in COMPOSED]
    if options.record:
        from .nodes.recorder import Recorder

        # stamps in simulated time in lockstep, from the /clock it records (as --use-sim-time would)
        factories.append(lambda: Recorder(intra_process=bus, bag_path=options.record, run_metadata=options.metadata,
                                          sim_time=made["plant"].mode == "lockstep"))
    status = run_nodes(factories, args, NAME)
    if bus is not None and bus.delivered:
        print(f"[{NAME}] intra-process: {bus.delivered} deliveries in {bus.wakeups} executor wake-ups",
              file=sys.stderr, flush=True)
    sys.exit(status)


if __name__ == "__main__":
    main()
