"""Bad or missing parameters: the node exits non-zero with one line naming the parameter."""

import subprocess

import pytest

from deadzone_es_ros.ros.orchestration.graph import find_executable
from tests.paths import PHYSICAL


def _run(node, *params, files=(PHYSICAL,)):
    cmd = [find_executable(node), "--ros-args"]
    for path in files:
        cmd += ["--params-file", path]
    for p in params:
        cmd += ["-p", p]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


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


def test_missing_parameter_file_value_is_named(tmp_path):
    partial = tmp_path / "partial.yaml"
    partial.write_text("/**:\n  ros__parameters:\n    model: physical\n    sample_time: 0.01\n")
    done = _run("plant", files=(str(partial),))
    assert done.returncode != 0
    assert "is missing" in done.stderr and "parameter '" in done.stderr
    assert "Traceback" not in done.stderr
