"""A restarted extremum seeker resumes from the estimate it kept (``extremum_seeker.state_file``),
not from δ̂(0); ``~/reset`` writes δ̂(0) back; a damaged state file is one line and exit 2."""

import json
import subprocess
import pytest

from tests.test_graph_seeker import SEEKER, Feeder, _call

pytestmark = pytest.mark.graph


def _seeker(graph, state):
    g = graph({**SEEKER, "extremum_seeker.state_file": str(state)}, mode="realtime",
              nodes=("extremum_seeker",), observers=0)
    return g, Feeder(g)


def test_a_restarted_seeker_resumes_from_its_state_file_and_reset_returns_to_delta_hat_0(graph, tmp_path):
    from std_srvs.srv import Trigger

    state = tmp_path / "seeker_state.json"
    g, feed = _seeker(graph, state)
    feed(60)
    tuned = g.observer.latest("delta_hat")
    result = g.stop()
    assert result.exit_codes == {"extremum_seeker": 0} and tuned != SEEKER["extremum_seeker.delta_hat_initial"]
    assert json.loads(state.read_text())["delta_hat"] == tuned           # kept at exit

    g, feed = _seeker(graph, state)
    assert "resumed delta_hat" in g.log_text("extremum_seeker")
    feed(1)
    first = g.observer.snapshot().values["delta_hat"][0]
    assert abs(first - tuned) < abs(first - SEEKER["extremum_seeker.delta_hat_initial"])
    reply = _call(g, Trigger, "/extremum_seeker/reset", Trigger.Request())
    assert reply.success
    assert json.loads(state.read_text())["delta_hat"] == SEEKER["extremum_seeker.delta_hat_initial"]
    g.stop()


def test_a_damaged_state_file_is_one_line_and_exit_2(tmp_path):
    from deadzone_es_ros.ros.orchestration.graph import find_executable

    state = tmp_path / "state.json"
    state.write_text("{not json")
    proc = subprocess.run([find_executable("extremum_seeker"), "--ros-args", "-p",
                           f"extremum_seeker.state_file:={state}"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "state file" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
