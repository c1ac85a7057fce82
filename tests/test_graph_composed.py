"""The graph composed in one process (graph_container): three rclpy nodes on one executor.

Its bit-identity with the separate processes and with simulate() is proven in
test_graph_lockstep.py (both variants); here: what composition changes at the edges.
"""

import pytest

from deadzone_es_ros.ros.orchestration.graph import Graph
from tests.paths import PHYSICAL


def test_a_composed_graph_refuses_to_restart_one_node(tmp_path):
    g = Graph([PHYSICAL], compose=True, log_dir=str(tmp_path))
    with pytest.raises(ValueError, match="composed in one process"):
        g.restart("plant")


def test_composition_needs_all_three_nodes(tmp_path):
    with pytest.raises(ValueError, match="all three"):
        Graph([PHYSICAL], compose=True, nodes=("plant", "controller"), log_dir=str(tmp_path))


def test_a_progress_observer_needs_a_recorder_to_keep_the_series(tmp_path):
    with pytest.raises(ValueError, match="needs a recorder"):
        Graph([PHYSICAL], observe="progress", log_dir=str(tmp_path))


@pytest.mark.graph
def test_a_tilt_stops_the_whole_container_with_status_3_for_each_node(graph):
    g = graph({"simulation.t_end": 100.0, "tilt_limit": 0.005}, mode="lockstep", compose=True)  # θ(0) = 0.01 rad
    assert g.run(timeout=120) == "plant exited"
    result = g.stop()
    assert result.exit_codes == {"plant": 3, "controller": 3, "extremum_seeker": 3}
    assert "tilt limit exceeded" in result.logs["plant"]
    assert "Traceback" not in result.logs["graph_container"]
    assert set(result.reports) >= {"plant", "controller"}          # every node's report at exit


@pytest.mark.graph
def test_a_composed_recorded_run_reads_its_summary_from_the_bag(tmp_path):
    import json
    import subprocess
    import sys

    bag = tmp_path / "bag"
    run = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "run", "--compose", "--t-end", "3",
                          "--es-start", "1", "--record", str(bag)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["steps"] == 300 and summary["exit_codes"] == {"plant": 0, "controller": 0,
                                                                 "extremum_seeker": 0, "recorder": 0}
    assert summary["topics"]["/theta"]["count"] == 300 and summary["topics"]["/u"]["count"] == 301
    again = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "summarize", str(bag)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["delta_hat_final"] == summary["delta_hat_final"]
