"""``--namespace`` on monitor, replay, plot and summarize: names resolve through
core.topology.resolve; a bag's run metadata records the graph's namespace, which plot,
summarize and replay default to."""

import json
import os
import subprocess
import sys

import pytest

from deadzone_es_ros.cli.verbs._common import resolve_user_topic, table_topic
from deadzone_es_ros.cli.verbs.replay import remap_topics
from deadzone_es_ros.core.parameters import defaults
from deadzone_es_ros.core.topology import BY_NAME
from deadzone_es_ros.io.bag import BagWriter
from tests.paths import DEADLINE_S, ROOT, wait_for
from tests.test_replay import DOMAIN, WAIT, Listener, float64_cdr, replay

STEPS = 300


def _cli(*arguments, env=None):
    return subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", *arguments], capture_output=True,
                          text=True, timeout=DEADLINE_S * 4, cwd=ROOT, env=env)


def make_namespaced_bag(path, namespace="/robot1", record_namespace=True):
    """A run of STEPS steps recorded in ``namespace`` (/robot1/theta …) with its run metadata."""
    writer = BagWriter(path, chunk_size=4096)
    series = {"/theta": lambda k: 0.01 * (-1) ** k, "/delta_hat": lambda k: 0.001 * k, "/cost": lambda k: 0.01,
              "/gradient": lambda k: 0.0, "/u": lambda k: 0.1, "/delta": lambda k: 0.001 * k}
    for topic in series:
        writer.add_topic(f"{namespace}{topic}", BY_NAME[topic].type)
    run = {"parameters": {**defaults(), "simulation.t_end": STEPS * 0.01, "extremum_seeker.cost_window": 10,
                          "extremum_seeker.period": 20},
           "mode": "lockstep", "model": "physical"}
    if record_namespace:
        run["namespace"] = namespace
    writer.set_run_metadata(run)
    for k in range(STEPS):
        for topic, value in series.items():
            writer.write(f"{namespace}{topic}", float64_cdr(value(k)), k * 10_000_000)
    writer.close()
    return path


def test_user_topics_resolve_into_the_namespace_and_table_rows_are_found_there():
    assert resolve_user_topic("/theta", "/robot1") == "/robot1/theta"
    assert resolve_user_topic("theta", "robot1/") == "/robot1/theta"
    assert resolve_user_topic("/clock", "/robot1") == "/clock"
    assert resolve_user_topic("/robot2/theta", "/robot1") == "/robot2/theta"      # absolute: as given
    assert resolve_user_topic("/rosout", "/robot1") == "/rosout"
    assert resolve_user_topic("/theta", "/") == "/theta"
    assert table_topic("/robot1/theta", "/robot1") is BY_NAME["/theta"]
    assert table_topic("/clock", "/robot1") is BY_NAME["/clock"]
    assert table_topic("/theta", "/robot1") is None and table_topic("/robot1/rosout", "/robot1") is None


def test_replay_remaps_the_bag_namespace_to_the_chosen_one():
    names = remap_topics(["/robot1/theta", "/clock", "/robot1/other"], "/robot1", "/robot2")
    assert names == {"/robot1/theta": "/robot2/theta", "/clock": "/clock", "/robot1/other": "/robot1/other"}
    assert remap_topics(["/robot1/u"], "/robot1", "/") == {"/robot1/u": "/u"}


def test_summarize_and_plot_default_to_the_namespace_the_bag_records(tmp_path):
    bag = make_namespaced_bag(tmp_path / "bag")
    done = _cli("summarize", str(bag), "--json", str(tmp_path / "s.json"))
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["steps"] == STEPS and summary["delta_hat_final"] == pytest.approx(0.001 * (STEPS - 1))
    assert json.loads((tmp_path / "s.json").read_text()) == summary
    done = _cli("plot", str(bag), "--out", str(tmp_path / "p.png"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "p.png").stat().st_size > 10000


def test_namespace_flag_overrides_the_bag_and_a_wrong_one_is_one_line(tmp_path):
    bag = make_namespaced_bag(tmp_path / "bag", record_namespace=False)      # a bag of a hand-started recorder
    without = _cli("summarize", str(bag))
    assert without.returncode == 2 and "Traceback" not in without.stderr
    assert len(without.stderr.strip().splitlines()) == 1
    assert "/theta" in without.stderr and "/robot1/theta" in without.stderr and "--namespace" in without.stderr
    with_ns = _cli("summarize", str(bag), "--namespace", "robot1")
    assert with_ns.returncode == 0, with_ns.stderr
    assert json.loads(with_ns.stdout)["steps"] == STEPS
    assert _cli("plot", str(bag), "--namespace", "/robot1", "--out", str(tmp_path / "p.png")).returncode == 0
    wrong = _cli("plot", str(bag), "--namespace", "/robot2", "--out", str(tmp_path / "q.png"))
    assert wrong.returncode == 2 and "/robot2/theta" in wrong.stderr and "Traceback" not in wrong.stderr


@pytest.fixture
def root_listener():
    pytest.importorskip("rclpy")
    node = Listener(topics=("/theta", "/u"))
    yield node
    node.close()


@pytest.mark.graph
def test_replay_plays_a_namespaced_bag_into_another_namespace(tmp_path, root_listener):
    bag = make_namespaced_bag(tmp_path / "bag")
    proc = replay(bag, "--namespace", "/", "--topics", "theta", "--rate", "4", *WAIT)
    assert proc.returncode == 0, proc.stderr
    assert f"replayed {STEPS} messages" in proc.stderr and "on /theta" in proc.stderr, proc.stderr
    root_listener.wait_for_count("/theta", STEPS)
    assert root_listener.values("/theta") == [0.01 * (-1) ** k for k in range(STEPS)]
    assert root_listener.values("/u") == []
    plant_only = replay(bag, "--namespace", "/", "--plant-outputs-only", "--rate", "4", *WAIT)
    assert plant_only.returncode == 0, plant_only.stderr
    root_listener.wait_for_count("/theta", 2 * STEPS)
    assert root_listener.values("/u") == []


@pytest.mark.graph
def test_monitor_looks_at_a_graph_in_its_namespace(graph):
    g = graph({"simulation.t_end": 1000.0, "physical.initial_state": [0.0, 0.0, 0.0, 0.0]}, mode="realtime",
              namespace="/robot3")
    wait_for(lambda: g.observer.count("/theta") >= 50, what="/robot3 running")
    env = dict(os.environ, ROS_DOMAIN_ID=str(g.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    echo = _cli("monitor", "echo", "/delta_hat", "--namespace", "/robot3", "--count", "2", "--duration", "60", env=env)
    assert echo.returncode == 0, echo.stderr
    assert echo.stdout.count("data:") == 2
    hz = _cli("monitor", "hz", "theta", "--namespace", "robot3", "--duration", "3", env=env)
    assert hz.returncode == 0, hz.stderr
    assert "/robot3/theta: average rate:" in hz.stdout, hz.stdout
    listing = _cli("monitor", "list", "--namespace", "/robot3", env=env)
    assert listing.returncode == 0, listing.stderr
    names = [line.split()[0] for line in listing.stdout.splitlines()[1:]]
    assert "/robot3/theta" in names and all(n.startswith("/robot3/") or n == "/clock" for n in names), names
    result = g.stop()
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, result.logs
