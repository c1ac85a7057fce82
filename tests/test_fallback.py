"""The safety layer's fallback stabiliser (core.fallback, issue 21.2): the LQG without compensation
that follows every tick holds the robot from any moment the controller goes silent, where the
motor-off watchdog alone lets it fall."""

import numpy as np
import pytest

from deadzone_es_ros.io.parameter_files import load_config
from deadzone_es_ros.core.fallback import FallbackStabiliser
from deadzone_es_ros.core.loop import build_controller, build_design, build_plant
from tests.paths import PHYSICAL


def _run(kill_step: int, after_kill: str, steps_after: int = 6000):
    """The thesis loop (δ̂ = 0: the Fig 4.4a limit cycle) with the fallback following it; from
    ``kill_step`` on the controller is gone and ``after_kill`` ('fallback' or 'motor_off') acts.
    Returns (peak |θ| after the kill, fallback, controller)."""
    config = load_config([PHYSICAL])
    plant, controller = build_plant(config), build_controller(config)
    fallback = FallbackStabiliser(build_design(config))
    delta = np.zeros(1)
    peak = 0.0
    for k in range(kill_step + steps_after):
        if k < kill_step:
            u = controller.command(delta)
            fallback.command()                      # computed every tick, as the loop does
        else:
            u = np.array([fallback.command() if after_kill == "fallback" else 0.0])
        u_applied, y, theta = plant.step(u)
        if k < kill_step:
            controller.update(y, u, u_applied)
        fallback.observe(y[0], float(u_applied[0]))
        if k >= kill_step:
            peak = max(peak, abs(float(theta[0])))
            if peak > 1.0:
                break
    return peak, fallback, controller


@pytest.mark.parametrize("kill_step", [137, 1000, 2471, 3333, 5000])
def test_the_fallback_holds_the_robot_from_any_moment_the_controller_stops(kill_step):
    peak, _, _ = _run(kill_step, "fallback")
    # the uncompensated loop's limit cycle (0.094 rad, Fig 4.4a) plus the hand-over: far inside tilt_limit 1.0
    assert peak < 0.15


def test_without_the_fallback_the_motor_off_watchdog_lets_the_robot_fall():
    peak, _, _ = _run(2471, "motor_off")
    assert peak > 1.0


def test_the_fallback_estimate_is_the_controllers_while_both_follow_the_applied_input():
    _, fallback, controller = _run(3000, "fallback", steps_after=0)
    np.testing.assert_allclose(fallback.x_hat, controller.x_hat[0], rtol=0, atol=1e-12)


def test_a_step_the_driver_failed_is_predicted_from_the_input_sent_without_an_innovation():
    config = load_config([PHYSICAL])
    design = build_design(config)
    fallback = FallbackStabiliser(build_design(config))
    fallback.observe([0.01, -0.02], 0.5)                  # some estimate away from 0
    before = fallback.x_hat
    fallback.predict(1.25)
    np.testing.assert_allclose(fallback.x_hat, design.A @ before + design.B * 1.25, rtol=0, atol=1e-15)


def test_the_fallback_still_holds_the_robot_when_the_driver_fails_steps_around_the_hand_over():
    """Steps whose y never came (a DriverError) are predicted, not skipped: the estimate stays on the robot."""
    config = load_config([PHYSICAL])
    plant, controller = build_plant(config), build_controller(config)
    fallback = FallbackStabiliser(build_design(config))
    delta, peak, kill = np.zeros(1), 0.0, 2471
    for k in range(kill + 3000):
        u = controller.command(delta) if k < kill else np.array([fallback.command()])
        u_applied, y, theta = plant.step(u)
        if k < kill:
            controller.update(y, u, u_applied)
        if kill - 5 <= k < kill + 20 and k % 3 == 0:       # the link lost y(k): the input sent is known
            fallback.predict(float(u[0]))
        else:
            fallback.observe(y[0], float(u_applied[0]))
        if k >= kill:
            peak = max(peak, abs(float(theta[0])))
    assert peak < 0.15
