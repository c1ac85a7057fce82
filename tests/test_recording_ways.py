"""Every bag a graph of ours records summarises and plots, however it was recorded:

* ``deadzone-es run --record BAG`` (the orchestrator gives the recorder the run record);
* ``ros2 run deadzone_es_ros recorder`` beside the nodes, with no run record given: it reads the
  nodes' parameters through their parameter services;
* ``graph_container --use-intra-process-comms --record BAG`` with no ``--record-metadata``: the
  composed recorder reads the composed nodes' parameters.

A lockstep run is bit-identical to ``simulate``, so each bag's ``summarize`` must equal
``simulate``'s summary of the same parameters. A graph whose nodes hold different values of a
parameter makes a bag that says so: its run record and ``summarize``. No wall-clock assertion.
"""

import json
import os
import subprocess
import sys

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
pytest.importorskip("rclpy")

from deadzone_es_ros.core.simulation import simulate  # noqa: E402
from deadzone_es_ros.core.summary import SUMMARY_KEYS, run_summary  # noqa: E402
from deadzone_es_ros.io.bag import BagReader  # noqa: E402
from deadzone_es_ros.io.parameter_files import load_config  # noqa: E402
from deadzone_es_ros.ros.orchestration.graph import Graph  # noqa: E402

from .paths import PHYSICAL, ROOT, ros_domain  # noqa: E402

pytestmark = pytest.mark.graph

T_END, ES_START = 5.0, 1.0
OVERRIDES = {"simulation.t_end": T_END, "extremum_seeker.start_time": ES_START}
DEADLINE_S = 300.0
BIN = os.path.dirname(sys.executable)
WAYS = ("deadzone-es run --record", "ros2 run recorder", "graph_container --record")
DOMAINS = dict(zip(WAYS, (ros_domain(k) for k in (44, 45, 46))))


class RecorderWithoutRunRecord(Graph):
    """The graph with a recorder started as a user does with ``ros2 run deadzone_es_ros recorder``:
    a bag path and nothing about the run (no ``run_metadata``)."""

    def recorder_command(self):
        cmd = super().recorder_command()
        index = next(i for i, arg in enumerate(cmd) if arg.startswith("run_metadata:="))
        return cmd[:index - 1] + cmd[index + 1:]          # without its "-p run_metadata:=…"


class ContainerWithoutRunRecord(Graph):
    """``graph_container --use-intra-process-comms --record BAG`` as a user types it: no
    ``--record-metadata``."""

    def command(self, node):
        cmd = super().command(node)
        if "--record-metadata" in cmd:
            index = cmd.index("--record-metadata")
            cmd = cmd[:index] + cmd[index + 2:]
        return cmd


def _cli(*args, domain, timeout=DEADLINE_S):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain))
    return subprocess.run([os.path.join(BIN, "deadzone-es"), *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=timeout)


@pytest.fixture(scope="module", params=WAYS)
def recorded(request, tmp_path_factory):
    """(way, bag) of one lockstep run of config/physical.yaml for T_END s, ES from ES_START s."""
    way = request.param
    base = tmp_path_factory.mktemp("way")
    bag = base / "bag"
    if way == "deadzone-es run --record":
        done = _cli("run", "--config", PHYSICAL, "--t-end", str(T_END), "--es-start", str(ES_START),
                    "--record", str(bag), domain=DOMAINS[way])
        assert done.returncode == 0, done.stderr[-3000:]
        return way, bag
    kind, extra = ((RecorderWithoutRunRecord, {}) if way == "ros2 run recorder"
                   else (ContainerWithoutRunRecord, {"compose": True, "intra_process": True}))
    with kind([PHYSICAL], OVERRIDES, mode="lockstep", domain_id=DOMAINS[way], record_bag=str(bag),
              log_dir=str(base / "logs"), match_timeout=DEADLINE_S, **extra) as graph:
        why = graph.run(timeout=DEADLINE_S)
        result = graph.stop()
    assert why == "done", graph.log_tails()
    assert result.exit_codes["recorder"] == 0, result.logs["recorder"][-3000:]
    # it knows the run's length from the plant's parameters: it says when every step is in
    steps = int(round(T_END / 0.01))
    assert f"all {steps} steps of the run recorded (/theta)" in result.logs["recorder"]
    return way, bag


@pytest.fixture(scope="module")
def reference():
    run = simulate(load_config([PHYSICAL], **OVERRIDES))
    return run_summary(run.signals, run.config, run.wall_time_s, run.stopped_reason)


def test_a_bag_from_each_way_of_recording_summarises_to_simulates_summary(recorded, reference, tmp_path):
    way, bag = recorded
    done = _cli("summarize", str(bag), "--json", str(tmp_path / "s.json"), domain=DOMAINS[way])
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert "warning" not in done.stderr and "parameter_conflicts" not in summary
    for key in SUMMARY_KEYS:
        if key != "wall_time_s":
            assert summary[key] == reference[key], (way, key)


def test_a_bag_from_each_way_of_recording_plots(recorded, tmp_path):
    way, bag = recorded
    out = tmp_path / "panels.png"
    done = _cli("plot", str(bag), "--out", str(out), domain=DOMAINS[way])
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(out) and out.stat().st_size > 10000


def test_a_bag_recorded_without_a_run_record_holds_what_each_node_ran_with(recorded):
    way, bag = recorded
    run = BagReader(bag).run_metadata()
    if way == "deadzone-es run --record":
        assert "node_parameters" not in run            # the orchestrator's record, as before
        return
    assert run["parameters_source"] == ("the composed nodes" if way == "graph_container --record"
                                        else "the nodes' parameter services")
    assert set(run["node_parameters"]) == {"plant", "controller", "extremum_seeker"} and run["missing_nodes"] == []
    assert run["parameter_conflicts"] == {}
    assert run["mode"] == "lockstep" and run["model"] == "physical" and run["namespace"] == "/"
    assert run["node_parameters"]["plant"]["simulation.t_end"] == T_END
    assert run["node_parameters"]["extremum_seeker"]["extremum_seeker.start_time"] == ES_START
    # what the graph's nodes declare, and no more (ROS's own use_sim_time is not a run parameter)
    assert "use_sim_time" not in run["parameters"] and run["parameters"]["sample_time"] == 0.01


def test_a_bag_of_nodes_that_disagree_on_a_parameter_says_so_in_its_record_and_summary(tmp_path):
    """The recorder asks each node through its parameter services, as a recorder started with
    ``ros2 run`` does (stand-in nodes named plant, controller and extremum_seeker, in this
    process): the controller runs with another sample time than the plant."""
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from deadzone_es_ros.ros.nodes.recorder import Recorder
    from deadzone_es_ros.ros.qos import topic_qos

    bag = tmp_path / "bag"
    rclpy.init(domain_id=ros_domain(47), signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        declared = {"plant": {"sample_time": 0.01, "mode": "lockstep", "plant.model": "physical"},
                    "controller": {"sample_time": 0.02, "mode": "lockstep", "plant.model": "physical"},
                    "extremum_seeker": {"sample_time": 0.01, "extremum_seeker.start_time": 0.0}}
        for name, params in declared.items():
            node = rclpy.create_node(name)
            for key, value in params.items():
                node.declare_parameter(key, value)
            nodes.append(node)
        recorder = Recorder(bag_path=str(bag), sim_time=True)    # no run record: it asks the nodes
        nodes.append(recorder)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        pubs = [nodes[0].create_publisher(Float64, topic, topic_qos(topic))
                for topic in ("/theta", "/delta_hat", "/cost", "/gradient")]
        deadline = time.monotonic() + DEADLINE_S
        while (any(v is None for v in recorder.node_parameters.values())
               or any(p.get_subscription_count() < 1 for p in pubs)):
            assert time.monotonic() < deadline, f"parameters read: {recorder.node_parameters}"
            executor.spin_once(timeout_sec=0.05)
        for k in range(5):
            for pub in pubs:
                pub.publish(Float64(data=float(k)))
        while recorder.received < 5 * len(pubs):
            assert time.monotonic() < deadline, f"recorded {recorder.received}"
            executor.spin_once(timeout_sec=0.05)
        recorder.close()
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    run = BagReader(bag).run_metadata()
    assert run["parameter_conflicts"] == {"sample_time": {"plant": 0.01, "controller": 0.02, "extremum_seeker": 0.01}}
    assert run["parameters"]["sample_time"] == 0.01              # the plant's: its loop took the samples
    assert run["node_parameters"]["controller"]["sample_time"] == 0.02
    done = _cli("summarize", str(bag), domain=ros_domain(47))
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["parameter_conflicts"] == run["parameter_conflicts"]
    assert ("warning: the graph's nodes disagree on sample_time (plant 0.01, controller 0.02, "
            "extremum_seeker 0.01)") in done.stderr
