"""SIGINT and SIGTERM: every node exits 0, without a traceback (within a generous deadline;
how fast a node stops is a host property, measured by benchmarks, not asserted here)."""

import os
import signal

import pytest

from tests.paths import DEADLINE_S, wait_for

pytestmark = pytest.mark.graph


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_each_node_exits_0_on_signal_without_traceback(graph, signum, mode):
    g = graph({"simulation.t_end": 1000.0}, mode=mode)
    wait_for(lambda: g.observer.count("/delta_hat") >= 50, what="50 steps")
    for name, proc in g.processes.items():
        assert proc.poll() is None, f"{name} died early:\n{g.log_tails([name])}"
    for proc in g.processes.values():                 # every node at once, as Ctrl-C in a terminal does
        os.killpg(proc.pid, signum)
    for proc in g.processes.values():
        proc.wait(timeout=DEADLINE_S)
    result = g.stop()
    assert not result.killed, result.killed
    for name in g.processes:
        assert result.exit_codes[name] == 0, f"{name}: {result.logs[name][-500:]}"
        assert "Traceback" not in result.logs[name], result.logs[name][-2000:]
