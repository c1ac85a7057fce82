"""The example UDP driver (deadzone_es_ros/drivers/udp_microcontroller.py) against a fake
microcontroller process on loopback (tests/fake_microcontroller.py, the WHEEL model behind the
true dead-zone): the LQG loop with a matched compensator (δ̂ = δ) balances through it, and a
dead link, a garbled frame and a late frame are each a DriverError for the steps they hit,
the late answer dropped by its sequence number, without the robot falling."""

import json
import subprocess
import sys

import numpy as np
import pytest

from deadzone_es_ros.core.driver import DriverError, DriverSample, PlantDriver
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.loop import build_controller, design_model
from deadzone_es_ros.drivers.udp_microcontroller import make_driver
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import DEADLINE_S, PHYSICAL, ROOT, wait_for


class Mcu:
    """The fake microcontroller process: faults and status over its stdin/stdout."""

    def __init__(self, watchdog_s: float):
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.fake_microcontroller", "--config", PHYSICAL,
                                      "--watchdog", str(watchdog_s)], cwd=ROOT, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        line = self.proc.stdout.readline()
        assert line.startswith("port "), line
        self.port = int(line.split()[1])

    def send(self, line: str) -> None:
        """A fault command, returning once the firmware has armed it (its ``ok``): the host's
        next command meets the fault, however loaded the machine."""
        self._write(line)
        answer = self.proc.stdout.readline()
        assert answer.strip() == "ok", answer

    def _write(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def status(self) -> dict:
        self._write("status")
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(DEADLINE_S)


class Loop:
    """The LQG + dead-zone inverse stepping the driver (δ fixed at the true dead-zone)."""

    def __init__(self, config, driver):
        self.controller = build_controller(config)
        self.driver = driver
        self.delta = np.array([config.plant.true_dead_zone])
        self.errors = 0
        self.theta_max = 0.0

    def step(self) -> DriverSample | None:
        u = self.controller.command(self.delta)
        try:
            sample = self.driver.step(float(u[0]))
        except DriverError:
            self.errors += 1
            return None
        applied = sample.u_applied if sample.u_applied is not None else float(u[0])
        self.controller.update(np.array([sample.y]), u, np.array([applied]))
        self.theta_max = max(self.theta_max, abs(sample.theta))
        return sample

    def run(self, steps: int) -> int:
        """``steps`` steps; returns how many succeeded."""
        return sum(self.step() is not None for _ in range(steps))


@pytest.fixture
def link():
    config = load_config([PHYSICAL])
    mcu = Mcu(watchdog_s=DEADLINE_S)      # the firmware watchdog out of the way (its own test below)
    driver = make_driver(config, {"port": str(mcu.port), "timeout": "0.5"})
    yield config, mcu, driver, Loop(config, driver)
    driver.close()
    mcu.close()


def test_the_example_driver_is_a_plant_driver_of_the_design_models_outputs(link):
    config, _, driver, loop = link
    assert isinstance(driver, PlantDriver)
    assert driver.output_names == design_model(config).output_names
    sample = loop.step()
    assert len(sample.y) == len(driver.output_names) and sample.u_applied is not None


def test_the_loop_balances_through_the_udp_link(link):
    config, mcu, _, loop = link
    assert loop.run(500) == 500
    status = mcu.status()
    assert status["steps"] == 500 and not status["fell"]
    assert loop.theta_max < config.plant.tilt_limit


def test_a_dead_link_is_a_driver_error_per_step_and_the_robot_does_not_fall(link):
    config, mcu, driver, loop = link
    loop.run(100)
    mcu.send("dead 5")
    assert loop.run(5) == 0 and loop.errors == 5
    assert loop.run(300) == 300
    status = mcu.status()
    assert status["lost_commands"] == 5 and not status["fell"]


def test_a_garbled_frame_is_dropped_and_the_step_fails_alone(link):
    config, mcu, driver, loop = link
    loop.run(100)
    mcu.send("garble")
    wait_for(lambda: loop.step() is None, what="the garbled answer")
    assert driver.dropped["garbled"] == 1 and loop.errors == 1
    assert loop.run(300) == 300
    assert not mcu.status()["fell"]


def test_a_late_frame_fails_its_step_and_is_dropped_by_sequence_later(link):
    config, mcu, driver, loop = link
    loop.run(100)
    mcu.send("late 2.0")                  # four times the driver's 0.5 s timeout
    wait_for(lambda: loop.step() is None, what="the step whose answer is late")
    # the late answer comes in while a later step waits for its own: dropped, that step succeeds
    wait_for(lambda: loop.step() is not None and driver.dropped["stale"] == 1, what="the late answer dropped")
    assert loop.errors == 1
    assert loop.run(300) == 300 and not mcu.status()["fell"]
    assert loop.theta_max < config.plant.tilt_limit


def test_the_firmware_watchdog_turns_the_motor_off_when_commands_stop():
    config = load_config([PHYSICAL])
    mcu = Mcu(watchdog_s=0.05)
    driver = make_driver(config, {"port": str(mcu.port), "timeout": "1.0"})
    try:
        Loop(config, driver).run(20)
        status = wait_for(lambda: (s := mcu.status())["motor_off_steps"] >= 10 and s, what="motor off steps")
        assert status["watchdog_trips"] == 1 and status["steps"] >= 30
    finally:
        driver.close()
        mcu.close()


@pytest.mark.parametrize("options, message", [({"baud": "9600"}, "unknown option(s) baud"),
                                              ({"port": "x"}, "invalid literal"),
                                              ({"port": "70000"}, "port must lie in 1..65535")])
def test_bad_driver_options_are_one_config_error(options, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make_driver(load_config([PHYSICAL]), options)
