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
    from_bag = json.loads(again.stdout)
    # the bag's run record holds the command-line parameters too (--es-start here, no --config)
    for key in ("delta_hat_final", "convergence_time_s", "cost_initial", "cost_final"):
        assert from_bag[key] == summary[key], key


def _container(*own, params=(), files=()):
    import subprocess

    from deadzone_es_ros.ros.orchestration.graph import find_executable

    cmd = [find_executable("graph_container"), *own, "--ros-args", "--params-file", PHYSICAL]
    for path in files:
        cmd += ["--params-file", path]
    for p in params:
        cmd += ["-p", p]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("own, words", [
    (("--use-intra-proces-comms",), "unknown argument"),
    (("--record-metadata", "meta.json"), "--record-metadata needs --record"),
    (("--record",), "expected one argument"),
])
def test_the_container_refuses_a_bad_option_in_one_line_with_status_2(own, words):
    done = _container(*own)
    assert done.returncode == 2 and words in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_container_refuses_bad_ros_arguments_in_one_line_with_status_2():
    import subprocess

    from deadzone_es_ros.ros.orchestration.graph import find_executable

    done = subprocess.run([find_executable("graph_container"), "--ros-args", "--params-file"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "bad ROS arguments" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


@pytest.mark.parametrize("recorder_params, params, words", [
    ("", ["mode:='realtime'"], "needs mode lockstep"),
    ("topics: ['/theta']", [], "keep /clock"),
])
@pytest.mark.graph
def test_a_composed_recorder_is_refused_in_real_time_and_without_its_clock(tmp_path, recorder_params, params,
                                                                           words):
    own = ("--record", str(tmp_path / "bag"))
    if recorder_params:          # the recorder's own parameters: a file section (-p would reach every node)
        extra = tmp_path / "recorder.yaml"
        extra.write_text(f"/**/recorder:\n  ros__parameters:\n    {recorder_params}\n")
        done = _container(*own, params=params, files=(str(extra),))
    else:
        done = _container(*own, params=params)
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and words in errors[0] and "Traceback" not in done.stderr, done.stderr


@pytest.mark.graph
def test_intra_process_comms_are_refused_in_real_time_in_one_line_with_status_2():
    done = _container("--use-intra-process-comms", params=["mode:='realtime'"])
    assert done.returncode == 2, done.stderr
    assert "needs mode lockstep" in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_intra_process_comms_need_a_composed_lockstep_graph(tmp_path):
    for keywords in ({"intra_process": True}, {"intra_process": True, "compose": True, "mode": "realtime"}):
        with pytest.raises(ValueError, match="intra_process needs compose"):
            Graph([PHYSICAL], log_dir=str(tmp_path), **keywords)


@pytest.mark.graph
def test_in_process_subscribers_are_in_the_ros_graph_and_deliveries_skip_dds(graph):
    """Intra-process: ``ros2 topic info`` still lists the seeker on /theta and the plant on /u
    (their DDS readers are kept for the graph), and the container says how many messages it
    delivered in process, without one executor wake-up each."""
    g = graph({"simulation.t_end": 2.0}, mode="lockstep", compose=True, intra_process=True)
    subscribers = {topic: {i.node_name for i in g.observer.node.get_subscriptions_info_by_topic(topic)}
                   for topic in ("/theta", "/u", "/delta", "/measurement")}
    assert subscribers == {"/theta": {"extremum_seeker", "graph_observer"}, "/u": {"plant", "graph_observer"},
                           "/delta": {"controller", "graph_observer"},
                           "/measurement": {"controller", "graph_observer"}}
    assert g.run(timeout=300) == "done"
    result = g.stop()
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}
    line = [text for text in result.logs["graph_container"].splitlines() if "intra-process:" in text]
    assert line, result.logs["graph_container"]
    delivered, wakeups = (int(word) for word in line[0].split() if word.isdigit())
    assert delivered >= 4 * 200 and wakeups < delivered        # θ, measurement, δ, u: each step


@pytest.mark.graph
def test_a_composed_recorder_refuses_to_lower_the_containers_threads_in_one_line(tmp_path):
    done = _container("--record", str(tmp_path / "bag"), params=["nice:=5"])
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "'nice'" in errors[0] and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "bag").exists()                  # refused before the bag is created
