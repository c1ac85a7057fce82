"""Every name of the graph is relative: two real-time graphs in /robot1 and /robot2 on one ROS
domain run side by side without seeing each other's messages; a bag recorded in a namespace
summarises like any other."""

import json
import subprocess
import sys

import pytest

from tests.paths import DEADLINE_S, wait_for

pytestmark = pytest.mark.graph


# At rest (x(0) = 0): the robots cannot fall while the second graph's start-up starves the first on
# a loaded host (the point here is which messages reach whom, not balancing).
AT_REST = {"simulation.t_end": 1000.0, "physical.initial_state": [0.0, 0.0, 0.0, 0.0]}


def test_two_graphs_in_two_namespaces_on_one_domain_do_not_see_each_other(graph):
    a = graph(AT_REST, mode="realtime", namespace="/robot1")
    b = graph(AT_REST, mode="realtime", namespace="/robot2", domain_id=a.domain_id)
    for g in (a, b):
        wait_for(lambda g=g: g.observer.count("/theta") >= 200, what=f"{g.namespace} running")
    infos = a.observer.node.get_publishers_info_by_topic("/robot1/u")
    assert [i.node_namespace for i in infos] == ["/robot1"]
    results = [g.stop() for g in (a, b)]
    for g, result in zip((a, b), results):
        assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, result.logs
        assert result.reports["plant"]["refused_u"] == 0           # never two publishers on its /u
        assert "publishers (" not in "".join(result.logs.values())


def test_run_in_a_namespace_names_its_topics_and_its_bag_summarises(tmp_path):
    bag = tmp_path / "bag"
    run = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "run", "--t-end", "3", "--es-start", "1",
                          "--namespace", "robot7", "--record", str(bag)], capture_output=True, text=True,
                         timeout=DEADLINE_S * 10)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert "/robot7/theta" in summary["topics"] and "/clock" in summary["topics"]
    again = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "summarize", str(bag)],
                           capture_output=True, text=True, timeout=DEADLINE_S * 4)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["delta_hat_final"] == summary["delta_hat_final"]
