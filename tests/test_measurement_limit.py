"""The controller's plausibility bound on /measurement (``controller.measurement_limit``): a y
beyond it is rejected like a non-finite sample (logged once per burst, counted in the
controller's report) and never reaches the filter, so u stays finite; a bad bound is one line
and exit 2. Real controller processes, a test publisher in the observer."""

import math
import os
import subprocess

import numpy as np
import pytest

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.ros.guards import within
from tests.paths import wait_for
from tests.test_graph_nan import _logged, _publisher


def test_the_bound_is_a_parameter_of_the_table_well_above_every_thesis_run():
    assert build_config({}).parameters["controller.measurement_limit"] == 1000.0
    for bad in (0.0, -1.0, float("nan"), float("inf"), 1e13):
        with pytest.raises(ConfigError, match="controller.measurement_limit"):
            build_config({"controller.measurement_limit": bad})


def test_within_accepts_finite_values_up_to_the_bound_only():
    valid = within(2.0)
    assert valid(2.0) and valid(-2.0) and valid(0.0)
    assert not valid(2.0000001) and not valid(-1e308) and not valid(math.nan) and not valid(math.inf)


def _measurement(value):
    from sensor_msgs.msg import JointState

    return JointState(name=["phi", "theta_dot", "u_applied"], position=[value, 0.0, 0.0])


@pytest.mark.graph
@pytest.mark.parametrize("limit,implausible", [(None, [1e6, -2e3, 1e308]), (0.5, [0.6, -0.51, 3.0])],
                         ids=["default-bound", "bound-0.5"])
def test_implausible_measurements_are_rejected_counted_and_u_stays_finite(graph, limit, implausible):
    from std_msgs.msg import Float64

    overrides = {} if limit is None else {"controller.measurement_limit": limit}
    g = graph(overrides, mode="realtime", nodes=("controller",), observers=0)
    delta, measurement = _publisher(g, "/delta"), _publisher(g, "/measurement")
    delta.publish(Float64(data=1.0))
    wait_for(lambda: g.observer.count("/u") >= 1, what="u(0)")
    values = [0.01] * 5 + implausible + [0.01] * 5 + [float("nan")] + [0.01] * 3
    for k, value in enumerate(values):
        before = g.observer.count("/u")
        measurement.publish(_measurement(value))
        wait_for(lambda: g.observer.count("/u") > before, what=f"u answering measurement #{k}")
    _logged(g, "controller", "/measurement: rejected non-finite or implausible sample")
    result = g.stop()
    assert result.exit_codes == {"controller": 0}, result.logs
    u = result.observed.series("u")
    assert np.all(np.isfinite(u)) and np.max(np.abs(u)) < 100.0
    report = result.reports["controller"]
    assert report["rejected_measurement"] == len(implausible) + 1        # the NaN too
    assert report["rejected_delta"] == 0 and report["published_u"] == len(values) + 1
    # one log line per burst: the implausible burst and the NaN
    assert g.log_text("controller").count("/measurement: rejected non-finite or implausible sample") == 2


@pytest.mark.graph
@pytest.mark.parametrize("value", ["-1.0", "0.0", ".nan", "abc"])
def test_a_bad_bound_stops_the_controller_with_one_line_and_status_2(value, tmp_path):
    from deadzone_es_ros.ros.orchestration.graph import find_executable

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    done = subprocess.run([find_executable("controller"), "--ros-args", "-p", f"controller.measurement_limit:={value}"],
                          capture_output=True, text=True, timeout=120, env=env, stdin=subprocess.DEVNULL)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr and "controller.measurement_limit" in done.stderr
