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
"""

from __future__ import annotations

import sys

from .lifecycle import run_nodes
from .nodes.controller import ControllerNode
from .nodes.extremum_seeker import ExtremumSeekerNode
from .nodes.plant import PlantNode

NAME = "graph_container"
#: The nodes it composes, in start order (the plant first: it owns the loop's clock).
COMPOSED = (PlantNode, ControllerNode, ExtremumSeekerNode)


def main(args=None) -> None:
    sys.exit(run_nodes(COMPOSED, args, NAME))


if __name__ == "__main__":
    main()
