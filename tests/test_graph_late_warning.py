"""A real-time loop that falls behind is reported while it happens (issue 21.8): the controller
stalled in bursts (SIGSTOP/SIGCONT) makes the plant warn about its late-control rate before the
bursts end, and say when it has recovered after them. Waits on events (θ samples, log lines)
with generous deadlines; no wall-clock assertion."""

import os
import signal

import pytest

from tests.paths import wait_for

pytestmark = pytest.mark.graph


def _stopped(pid: int) -> bool:
    return open(f"/proc/{pid}/stat").read().split(") ")[1][0] == "T"


def test_a_controller_stalled_in_bursts_is_warned_while_it_happens_and_the_recovery_said(graph):
    # a 10 s watchdog and a 10 rad tilt stop: the stalls must only make controls late, not end the run
    g = graph({"simulation.t_end": 1000.0, "command_timeout": 10.0, "tilt_limit": 10.0, "plant.late_window": 1.0,
               "plant.late_warn_fraction": 0.3, "plant.late_recover_fraction": 0.1}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    controller, plant = g.processes["controller"], g.processes["plant"]
    warned_during_bursts = False
    for _ in range(200):                           # bursts until the plant says it, at most 200
        os.kill(controller.pid, signal.SIGSTOP)
        try:
            wait_for(lambda: _stopped(controller.pid), what="the controller stopped")
            before = g.observer.count("/theta")
            # 5 periods stalled, 5 running: half the controls late (events: the plant's θ count)
            wait_for(lambda: g.observer.count("/theta") >= before + 5 or plant.poll() is not None,
                     what="5 measurements while the controller is stopped")
        finally:
            os.kill(controller.pid, signal.SIGCONT)
        before = g.observer.count("/theta")
        wait_for(lambda: g.observer.count("/theta") >= before + 5 or plant.poll() is not None,
                 what="5 measurements while the controller runs")
        if "falling behind" in g.log_text("plant"):
            warned_during_bursts = True
            break
    assert warned_during_bursts, g.log_tails(["plant"])
    # the bursts are over: the recovery is said (the late fraction over 1 s back at or below 10 %)
    wait_for(lambda: "caught up" in g.log_text("plant").split("falling behind", 1)[1], timeout=240,
             what="the plant saying the loop has caught up")
    result = g.stop()
    assert result.exit_codes["plant"] == 0, result.logs["plant"]
    assert result.reports["plant"]["late_warnings"] >= 1
