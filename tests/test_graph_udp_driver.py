"""The example robot driver behind the plant node (issue 18 item 2): the plant loop and its safety
layer step the UDP microcontroller driver (deadzone_es_ros/drivers/udp_microcontroller.py, one
file, no loop logic of its own) against the fake microcontroller process on loopback, in a real-
time graph with the controller and the seeker; a dead link, a garbled frame and a late frame are
driver failures for the steps they hit, and the robot never reaches the tilt limit."""

import pytest

from tests.paths import wait_for
from tests.test_udp_driver import Mcu

pytestmark = pytest.mark.graph

DRIVER = "deadzone_es_ros.drivers.udp_microcontroller:make_driver"


def test_the_udp_example_driver_behind_the_plant_loop_survives_a_dead_garbled_and_late_link(graph):
    mcu = Mcu(watchdog_s=0.1)
    try:
        g = graph({"simulation.t_end": 1000.0, "plant.driver": DRIVER,
                   "plant.driver_options": f"port={mcu.port},timeout=0.004"}, mode="realtime")
        wait_for(lambda: g.observer.count("/theta") >= 300, what="the robot balancing through the link")
        for fault in ("dead 20", "garble", "late 0.05"):
            mcu.send(fault)
            seen = g.observer.count("/theta")
            wait_for(lambda: g.observer.count("/theta") >= seen + 200, what=f"200 steps after '{fault}'")
        assert g.processes["plant"].poll() is None, g.log_tails(["plant"])      # still balancing
        status = mcu.status()
        result = g.stop()
    finally:
        mcu.close()
    plant = result.reports["plant"]
    assert result.exit_codes["plant"] == 0, result.logs["plant"][-3000:]
    assert plant["driver"] == DRIVER
    assert plant["driver_failures"] >= 20 + 1 + 1            # every lost, garbled and late answer
    assert not status["fell"] and status["theta_max"] < 0.5, status
    assert "tilt limit exceeded" not in result.logs["plant"]
