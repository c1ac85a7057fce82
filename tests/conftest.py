"""Shared test setup. FIRST: localhost-only discovery and a ROS domain for this test run,
before anything imports rclpy (every graph test and every node process inherits them)."""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))

import pytest  # noqa: E402

from tests.paths import CLMOESP, PHYSICAL, ROOT  # noqa: E402,F401


@pytest.fixture
def physical_config():
    """Path of config/physical.yaml (the complete thesis experiment)."""
    return PHYSICAL


@pytest.fixture
def graph(tmp_path):
    """Factory: ``graph(overrides, mode=..., nodes=..., ...)`` returns a started
    :class:`deadzone_es_ros.orchestration.Graph` on config/physical.yaml (logs in tmp_path);
    every graph is stopped at teardown, whatever the test did."""
    from deadzone_es_ros.ros.orchestration.graph import Graph

    graphs = []

    def start(overrides=None, param_files=(PHYSICAL,), **kwargs):
        kwargs.setdefault("log_dir", str(tmp_path / f"graph{len(graphs)}"))
        g = Graph(list(param_files), overrides or {}, **kwargs)
        graphs.append(g)
        g.start()
        return g

    yield start
    for g in graphs:
        g.stop()
