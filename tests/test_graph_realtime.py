"""Real-time mode: the plant's wall timer paces the graph and the loop closes.

Behaviour only (it runs, closes the loop, every topic counts); the 100 Hz rate and its jitter
are a property of the host and are measured by ``deadzone-es bench graph``.
"""

import numpy as np
import pytest

from tests.paths import wait_for

pytestmark = pytest.mark.graph

STEPS = 300


def test_realtime_graph_closes_the_loop_and_publishes_every_topic(graph):
    # a watchdog of 1 s and a 10 rad tilt stop: a loaded host may stall the controller for more than
    # the default 0.1 s, and the motor-off that follows must not end this behavioural test
    g = graph({"simulation.t_end": 1000.0, "extremum_seeker.start_time": 0.0, "command_timeout": 1.0,
               "tilt_limit": 10.0}, mode="realtime")
    wait_for(lambda: min(g.observer.count(t) for t in ("/theta", "/u", "/delta_hat", "/measurement")) >= STEPS,
             timeout=120, what=f"{STEPS} samples on /theta, /u, /delta_hat, /measurement")
    for name, proc in g.processes.items():
        assert proc.poll() is None, f"{name} exited early:\n{g.log_tails([name])}"
    result = g.stop()
    seen = result.observed
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, (result.killed, result.logs)
    assert "/clock" not in seen.counts or seen.counts["/clock"] == 0     # lockstep only
    for name in ("theta", "u", "delta", "delta_hat", "cost", "gradient"):
        values = seen.series(name)
        assert len(values) >= STEPS and np.all(np.isfinite(values)), name
    # closed loop: the controller answers the measurements with a varying u, the seeker answers θ
    assert np.ptp(seen.series("u")) > 0 and np.ptp(seen.series("theta")) > 0
    assert np.ptp(seen.series("cost")) > 0                                # ES on from 0 s: J is computed
    # the stamped command (issue 21.8): every u also on /u_stamped, stamped with a measurement the
    # plant sent (or 0 for u(0)); the plant follows it and ignores the plain copies
    assert seen.counts["/u_stamped"] >= STEPS
    answered = set(result.observed.answer_stamps_ns.tolist()) - {0}
    assert answered and answered <= set(seen.measurement_stamps_ns.tolist())
    assert "stamped commands (/u_stamped) arrive" in result.logs["plant"]
    assert result.reports["plant"]["plain_u_ignored"] >= STEPS
    assert "realtime statistics" in result.logs["plant"]
    assert "Traceback" not in "".join(result.logs.values())
