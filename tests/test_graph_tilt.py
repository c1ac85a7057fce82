"""A tilt beyond tilt_limit stops the plant with exit status 3 and says so."""

import pytest

pytestmark = pytest.mark.graph


def test_plant_exits_3_and_logs_when_the_tilt_limit_is_exceeded(graph):
    g = graph({"simulation.t_end": 100.0, "tilt_limit": 0.005}, mode="lockstep")   # θ(0) = 0.01 rad
    assert g.run(timeout=120) == "plant exited"
    result = g.stop()
    assert result.exit_codes["plant"] == 3
    assert "tilt limit exceeded" in result.logs["plant"]
    assert result.observed.counts["/theta"] == 1                  # θ(0) published before stopping
    for name in ("controller", "extremum_seeker"):
        assert result.exit_codes[name] == 0, f"{name} (killed: {result.killed}):\n{result.logs[name][-3000:]}"
