"""The plant loop's safety layer while the controller is gone or behind (issue 21.2 and 21.8):
the fallback stabiliser in the watchdog's place (plant.on_command_loss), and the late-control
rate said while it happens. Fake clock, the simulated driver or a fake one: no wall-clock time."""

import numpy as np
import pytest

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.driver import SimulatedDriver
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.fallback import FallbackStabiliser
from deadzone_es_ros.core.loop import build_controller, build_design
from deadzone_es_ros.core.plant_loop import LockstepPacing, PlantLoop, RealtimePacing, TiltStop
from deadzone_es_ros.ros.realtime import PeriodicSchedule
from tests.test_plant_loop import MS, FakeClock, FakeDriver, Outputs


def _loop(cfg, driver):
    clock, outputs, lines = FakeClock(), Outputs(), []
    loop = PlantLoop(cfg, driver, outputs, lambda level, line: lines.append((level, line)))
    pacing = RealtimePacing(loop, clock_ns=clock, wall_clock_ns=clock)
    pacing.start()
    schedule = PeriodicSchedule(loop.step_ns, 0, clock=clock, sleep_until=clock.sleep_until)
    schedule.start(0)
    return loop, pacing, outputs, schedule, clock, lines


def _controller_killed(on_command_loss: str, kill_step: int, restart_step: int | None = None, steps: int = 4000):
    """The real-time loop on the simulated robot with the graph's controller answering each
    measurement (its u taken at the next tick), SIGKILLed at ``kill_step`` (no u from then on),
    back with a fresh filter at ``restart_step``. Returns (loop, peak |θ| after the kill, lines)."""
    cfg = build_config({"simulation.t_end": 100.0, "command_timeout": 0.1, "plant.on_command_loss": on_command_loss})
    loop, pacing, outputs, schedule, clock, lines = _loop(cfg, SimulatedDriver(cfg))
    controller, delta = build_controller(cfg), np.zeros(1)
    u = float(controller.command(delta)[0])
    peak = 0.0
    for _ in range(steps):
        tick = schedule.wait()
        k = tick.index
        if restart_step is not None and k == restart_step:
            controller = build_controller(cfg)            # a new process: x̂ = 0
            u = float(controller.command(delta)[0])
        alive = k < kill_step or (restart_step is not None and k >= restart_step)
        if alive:
            pacing.command(u, clock())
        pacing.tick(tick)                                  # raises TiltStop past tilt_limit
        (y, _stamp), theta = outputs.of("measurement")[-1], outputs.of("theta")[-1][0]
        if alive:
            controller.update(np.array([y[:-1]]), np.array([u]), np.array([y[-1]]))
            u = float(controller.command(delta)[0])
        if k >= kill_step:
            peak = max(peak, abs(theta))
    return loop, peak, lines


@pytest.mark.parametrize("kill_step", [300, 1777, 2903])
def test_a_silent_controller_is_replaced_by_the_fallback_stabiliser_and_the_robot_stays_up(kill_step):
    loop, peak, lines = _controller_killed("fallback", kill_step)
    assert peak < 0.2                       # tilt_limit 1.0: the uncompensated limit cycle and the hand-over
    assert loop.fallback_takeovers == 1 and loop.watchdog_trips == 1
    # 10 ticks of the last u (command_timeout 0.1 s; ±1 for the float comparison of the timeout), then it
    assert abs(loop.fallback_ticks - (4000 - kill_step - 10)) <= 1
    assert [line for level, line in lines if "fallback stabiliser in charge" in line and level == "warning"]


def test_with_on_command_loss_motor_off_the_silent_controller_lets_the_robot_fall():
    with pytest.raises(TiltStop):
        _controller_killed("motor_off", 1777)


def test_a_restarted_controller_takes_over_from_the_fallback_and_it_is_said_once_each_way():
    loop, peak, lines = _controller_killed("fallback", 1000, restart_step=1200, steps=3000)
    # the new controller starts from x̂ = 0: its own filter's transient, well inside tilt_limit 1.0
    assert peak < 0.5 and loop.fallback_takeovers == 1 and abs(loop.fallback_ticks - 190) <= 1
    said = [line for _, line in lines if "fallback" in line]
    assert len(said) == 2 and "in charge" in said[0] and said[1].startswith("u is back")
    assert not loop.motor_off


def test_the_fallback_follows_every_tick_with_the_applied_input_and_predicts_a_failed_step():
    cfg = build_config({"simulation.t_end": 1.0, "command_timeout": 0.05})
    driver = FakeDriver(fail_at={3})
    loop, pacing, outputs, schedule, clock, _ = _loop(cfg, driver)
    reference = FallbackStabiliser(build_design(cfg))
    for k in range(12):
        tick = schedule.wait()
        if k < 2:
            pacing.command(0.5 + k, clock())
        expected = min(max(reference.command(), -20.0), 20.0)     # u_fb(k) from x̂(k|k-1), saturated
        pacing.tick(tick)
        sent = driver.commands[-1]
        if k >= 7:                                                 # > 50 ms after the last u (tick 1)
            assert sent == expected
        if k == 3:
            reference.predict(sent)
        else:
            reference.observe((float(k), -float(k)), sent / 2)    # the fake's applied input: u / 2
    np.testing.assert_array_equal(loop.fallback.x_hat, reference.x_hat)
    assert loop.fallback_ticks == 5


def test_before_the_first_u_the_motor_is_off_even_with_the_fallback():
    cfg = build_config({"simulation.t_end": 1.0})
    loop, pacing, _, schedule, _, lines = _loop(cfg, FakeDriver())
    for _ in range(20):
        pacing.tick(schedule.wait())
    assert loop.driver.commands == [0.0] * 20 and loop.fallback_takeovers == 0 and not lines


def test_lockstep_has_no_fallback_and_no_late_rate():
    loop = PlantLoop(build_config({}), FakeDriver(), Outputs())
    LockstepPacing(loop).start()
    assert loop.fallback is None and loop.late_rate is None


def test_motor_off_arms_no_fallback_in_real_time():
    loop, *_ = _loop(build_config({"plant.on_command_loss": "motor_off"}), FakeDriver())
    assert loop.fallback is None and loop.late_rate is not None


# -- the late-control rate (21.8) ----------------------------------------------------------------
def test_a_loop_falling_behind_is_warned_while_it_happens_and_its_recovery_said():
    cfg = build_config({"simulation.t_end": 100.0, "command_timeout": 1.0, "plant.late_window": 0.5,
                        "plant.late_warn_fraction": 0.2, "plant.late_recover_fraction": 0.05})
    loop, pacing, _, schedule, clock, lines = _loop(cfg, FakeDriver())
    behind_at = recovered_at = None
    for k in range(400):
        tick = schedule.wait()
        if not 100 <= k < 200 or k % 2:           # ticks 100-199: every other u missing (a stalled controller)
            pacing.command(0.0, clock())
        pacing.tick(tick)
        said = [line for _, line in lines]
        if behind_at is None and any(line.startswith("falling behind") for line in said):
            behind_at = k
        if recovered_at is None and any(line.startswith("caught up") for line in said):
            recovered_at = k
    assert behind_at is not None and 100 < behind_at < 200          # while it happens, not at the end
    assert recovered_at is not None and 200 <= recovered_at < 400
    assert loop.late_warnings == 1 and loop.realtime_report()["late_warnings"] == 1
    warning = next(level for level, line in lines if line.startswith("falling behind"))
    assert warning == "warning"


def test_recover_fraction_not_below_warn_fraction_is_refused_in_one_line():
    with pytest.raises(ConfigError, match="plant.late_recover_fraction"):
        build_config({"plant.late_warn_fraction": 0.1, "plant.late_recover_fraction": 0.1})


def test_the_report_counts_takeovers_and_ticks_in_charge():
    loop, _, _ = _controller_killed("fallback", 500, steps=800)
    report = loop.realtime_report()
    assert report["on_command_loss"] == "fallback"
    assert report["fallback_takeovers"] == 1 and abs(report["fallback_ticks"] - 290) <= 1


