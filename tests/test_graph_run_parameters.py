"""A running node of a ``run`` graph reports the parameters ``simulate`` resolves (issue 21
item 1): two parameter files and command-line overrides, asked over the node's own parameter
service, as ``ros2 param get`` does. The old graph passed the files and ``-p`` overrides, and
rcl let the second file beat ``-p``: the plant reported fast.yaml's t_end 60.0."""

import os

import pytest

from deadzone_es_ros.cli import build_parser
from deadzone_es_ros.cli.verbs._common import experiment_from_args
from tests.paths import DEADLINE_S, PHYSICAL, ROOT

pytestmark = pytest.mark.graph

FAST = os.path.join(ROOT, "config", "fast.yaml")


def _get_parameters(domain_id, node_name, names):
    """{name: value} from ``node_name``'s /get_parameters service, in a context of its own."""
    import rclpy
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = rclpy.create_node("parameter_probe", context=context)
        client = AsyncParameterClient(node, node_name)
        assert client.wait_for_services(timeout_sec=DEADLINE_S), f"{node_name}: no parameter service"
        future = client.get_parameters(list(names))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=DEADLINE_S)
        assert future.done(), f"{node_name}: no answer to get_parameters"
        return {name: parameter_value_to_python(value) for name, value in zip(names, future.result().values)}
    finally:
        rclpy.try_shutdown(context=context)


def test_run_graph_nodes_report_the_parameters_simulate_resolves(graph):
    argv = ["--config", PHYSICAL, "--config", FAST, "--t-end", "400", "--es-start", "25",
            "--set", "extremum_seeker.hold_max:=4"]
    expected = experiment_from_args(build_parser().parse_args(["simulate", *argv])).parameters
    from deadzone_es_ros.cli.verbs.run import build_graph

    args = build_parser().parse_args(["run", "--log-dir", str(graph.base / "run"), *argv])
    g = build_graph(args)
    graph.graphs.append(g)                      # stopped at teardown, whatever happens here
    g.start()
    plant = _get_parameters(g.domain_id, "/plant", ["simulation.t_end", "seed"])
    seeker = _get_parameters(g.domain_id, "/extremum_seeker",
                             ["extremum_seeker.start_time", "extremum_seeker.hold_max", "extremum_seeker.estimator"])
    assert plant == {"simulation.t_end": 400.0, "seed": expected["seed"]}
    assert expected["simulation.t_end"] == 400.0
    assert seeker == {name: expected[name] for name in seeker} == {
        "extremum_seeker.start_time": 25.0, "extremum_seeker.hold_max": 4, "extremum_seeker.estimator": "secant"}
