"""SIGINT and SIGTERM: every node exits 0 within 2 s, without a traceback."""

import os
import signal
import time

import pytest


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_each_node_exits_0_within_2_s_on_signal_without_traceback(graph, signum, mode):
    g = graph({"simulation.t_end": 1000.0}, mode=mode)
    if mode == "lockstep":
        g.run(sim_duration=2.0, timeout=30)
    else:
        g.run(wall_duration=2.0)
    for name, proc in g.processes.items():
        assert proc.poll() is None, f"{name} died early"
    took = {}
    for name, proc in g.processes.items():
        started = time.monotonic()
        os.killpg(proc.pid, signum)
        proc.wait(timeout=10)
        took[name] = time.monotonic() - started
    result = g.stop()
    for name, seconds in took.items():
        assert result.exit_codes[name] == 0, f"{name}: {result.logs[name][-500:]}"
        assert seconds < 2.0, f"{name} took {seconds:.2f} s"
        assert "Traceback" not in result.logs[name]
