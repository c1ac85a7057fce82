"""The real-time loop survives what robots do: a stalled plant skips (never replays) the steps it
missed, and a plant whose controller is gone turns its motor off (watchdog)."""

import os
import signal

import pytest

from tests.paths import wait_for

pytestmark = pytest.mark.graph


def test_a_stalled_plant_skips_the_missed_steps_and_keeps_balancing(graph):
    g = graph({"simulation.t_end": 1000.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    plant = g.processes["plant"]
    os.kill(plant.pid, signal.SIGSTOP)
    try:
        # a 2 s pause is the stall itself, not a wait for an event
        wait_for(lambda: os.path.exists(f"/proc/{plant.pid}/stat")
                 and open(f"/proc/{plant.pid}/stat").read().split(") ")[1][0] == "T", what="the plant stopped")
        import time
        time.sleep(2.0)
    finally:
        os.kill(plant.pid, signal.SIGCONT)
    wait_for(lambda: "skipped to now" in g.log_text("plant"), what="the plant reporting the stall")
    after = g.observer.count("/theta")
    wait_for(lambda: g.observer.count("/theta") >= after + 100, what="100 steps after the stall")
    assert plant.poll() is None, g.log_tails(["plant"])          # still balancing: no tilt stop
    result = g.stop()
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, result.logs
    assert result.reports["plant"]["missed_steps"] >= 100


def test_the_plant_turns_its_motor_off_when_the_controller_is_gone(graph):
    g = graph({"simulation.t_end": 1000.0, "tilt_limit": 10.0}, mode="realtime")
    wait_for(lambda: g.observer.count("/theta") >= 100, what="the loop running")
    os.killpg(g.processes["controller"].pid, signal.SIGKILL)
    wait_for(lambda: "motor off (u = 0) until u returns" in g.log_text("plant"), what="the watchdog tripping")
    result = g.stop()
    assert result.reports["plant"]["watchdog_trips"] == 1
    assert result.exit_codes["plant"] in (0, 3)        # motor off: the simulated robot may fall (tilt stop)
