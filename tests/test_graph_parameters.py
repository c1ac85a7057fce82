"""Bad parameters: the node exits non-zero with one line naming the parameter. Missing ones
take their defaults (a node needs no parameter file; the old name ``model`` still works)."""

import subprocess

import pytest

from deadzone_es_ros.ros.orchestration.graph import find_executable
from tests.paths import PHYSICAL

pytestmark = pytest.mark.graph       # every test here starts a node process


def _run(node, *params, files=(PHYSICAL,)):
    cmd = [find_executable(node), "--ros-args"]
    for path in files:
        cmd += ["--params-file", path]
    for p in params:
        cmd += ["-p", p]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("node, param, name", [
    ("extremum_seeker", "extremum_seeker.period:=100", "extremum_seeker.period"),   # L ≤ N = 180
    ("extremum_seeker", "extremum_seeker.amplitude:=-1.0", "extremum_seeker.amplitude"),
    ("plant", "sample_time:=0.0", "sample_time"),
    ("plant", "mode:='fast'", "mode"),
    ("controller", "controller.estimator_form:='current'", "controller.estimator_form"),
    ("controller", "observers:=-1", "observers"),
])
def test_out_of_range_parameter_exits_non_zero_naming_it(node, param, name):
    done = _run(node, param)
    assert done.returncode != 0
    output = done.stdout + done.stderr
    assert f"'{name}'" in output
    assert "Traceback" not in output
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


@pytest.mark.parametrize("files", ["partial", "none"])
def test_missing_parameters_take_their_defaults_and_the_node_starts(tmp_path, files):
    """Past parameter validation the plant waits for its subscribers: with nobody there it gives
    up after match_timeout, naming the unmatched topics (so it did start, on defaults)."""
    partial = tmp_path / "partial.yaml"
    partial.write_text("/**:\n  ros__parameters:\n    model: physical\n    sample_time: 0.01\n")
    done = _run("plant", "match_timeout:=1.0", files=(str(partial),) if files == "partial" else ())
    output = done.stdout + done.stderr
    assert "is missing" not in output and "Traceback" not in output
    assert done.returncode != 0
    assert "match_timeout" in output and "/theta" in output, output
