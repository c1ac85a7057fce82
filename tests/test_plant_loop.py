"""The plant loop and its safety layer (core/plant_loop.py), with a fake driver, fake outputs
and an injected clock: every driver gets the same watchdog, saturation, tilt stop, stall policy
and statistics. No wall-clock time anywhere: time here is the fake clock's."""

import textwrap

import numpy as np
import pytest

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.driver import (DriverError, DriverSample, SimulatedDriver, load_driver,
                                         parse_options)
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.plant_loop import PACINGS, LockstepPacing, PlantLoop, RealtimePacing, TiltStop
from deadzone_es_ros.ros.realtime import PeriodicSchedule

MS = 1_000_000


class FakeDriver:
    """Records every u it is given; returns θ from a script (or 0.0), and may fail a step."""

    output_names = ("a", "b")

    def __init__(self, thetas=(), knows_applied=True, fail_at=()):
        self.commands = []
        self.thetas = list(thetas)
        self.knows_applied = knows_applied
        self.fail_at = set(fail_at)
        self.closed = False

    def step(self, u):
        k = len(self.commands)
        self.commands.append(u)
        if k in self.fail_at:
            raise DriverError("no answer within 2 ms")
        theta = self.thetas[k] if k < len(self.thetas) else 0.0
        return DriverSample((float(k), -float(k)), theta, u / 2 if self.knows_applied else None)

    def close(self):
        self.closed = True


class Outputs:
    def __init__(self):
        self.sent = []
        self.flushed = 0

    def publish_measurement(self, y, u_applied, stamp_ns):
        self.sent.append(("measurement", tuple(y) + (u_applied,), stamp_ns))

    def publish_theta(self, theta):
        self.sent.append(("theta", theta))

    def publish_clock(self, k):
        self.sent.append(("clock", k))

    def prepare_messages(self):
        pass

    def flush(self):
        self.flushed += 1

    def of(self, kind):
        return [entry[1:] for entry in self.sent if entry[0] == kind]


class FakeClock:
    def __init__(self, start=0):
        self.now = start

    def __call__(self):
        return self.now

    def sleep_until(self, target):
        self.now = max(self.now, target)


def config(**overrides):
    values = {"simulation.t_end": 1.0, "command_timeout": 0.05, "actuator_limit": 5.0, "tilt_limit": 0.5}
    values.update(overrides)
    return build_config(values)


def realtime(driver, clock, cfg=None, commands=None):
    """A real-time loop on the fake clock; ``commands[k]`` (u, arrival ns) reach it just before tick k."""
    outputs = Outputs()
    loop = PlantLoop(cfg or config(), driver, outputs)
    pacing = RealtimePacing(loop, clock_ns=clock, wall_clock_ns=lambda: clock() + 1_000 * MS)
    pacing.start()
    schedule = PeriodicSchedule(10 * MS, 0, clock=clock, sleep_until=clock.sleep_until)
    schedule.start(0)
    return loop, pacing, outputs, schedule


def run_ticks(pacing, schedule, n, command_at=lambda k: None):
    for _ in range(n):
        tick = schedule.wait()
        command = command_at(tick.index)
        if command is not None:
            pacing.command(*command)
        pacing.tick(tick)


def test_a_lockstep_step_publishes_theta_then_the_measurement_stamped_t_k_then_the_next_clock():
    outputs = Outputs()
    loop = PlantLoop(config(), FakeDriver(), outputs)
    pacing = LockstepPacing(loop)
    pacing.start()
    pacing.command(1.0)
    pacing.command(2.0)
    assert [entry[0] for entry in outputs.sent] == ["clock", "theta", "measurement", "clock",
                                                    "theta", "measurement", "clock"]
    assert outputs.of("measurement")[1] == ((1.0, -1.0, 1.0), 10 * MS)
    assert outputs.of("clock") == [(0,), (1,), (2,)]


def test_the_safety_layer_saturates_u_before_the_driver_sees_it():
    driver = FakeDriver()
    pacing = LockstepPacing(PlantLoop(config(), driver, Outputs()))
    pacing.start()
    for u in (7.0, -9.0, 3.0):
        pacing.command(u)
    assert driver.commands == [5.0, -5.0, 3.0]


def test_a_driver_that_does_not_know_the_applied_input_reports_the_command_sent_after_the_safety_layer():
    outputs = Outputs()
    pacing = LockstepPacing(PlantLoop(config(), FakeDriver(knows_applied=False), outputs))
    pacing.start()
    pacing.command(12.0)
    assert outputs.of("measurement")[0][0] == (0.0, -0.0, 5.0)


def test_a_rejected_u_is_replaced_by_the_last_valid_one_in_lockstep():
    driver = FakeDriver()
    pacing = LockstepPacing(PlantLoop(config(), driver, Outputs()))
    pacing.start()
    pacing.command(1.5)
    pacing.command(None)
    assert driver.commands == [1.5, 1.5]


def test_the_tilt_stop_delivers_theta_flushes_and_raises_status_3():
    outputs = Outputs()
    loop = PlantLoop(config(), FakeDriver(thetas=(0.1, 0.7)), outputs)
    pacing = LockstepPacing(loop)
    pacing.start()
    pacing.command(0.0)
    with pytest.raises(TiltStop) as stop:
        pacing.command(0.0)
    assert stop.value.status == 3 and outputs.flushed == 1 and not loop.running
    assert outputs.of("theta")[-1] == (0.7,) and outputs.of("clock")[-1] == (1,)     # no clock after the stop


def test_a_non_finite_theta_is_a_tilt_stop_too():
    pacing = LockstepPacing(PlantLoop(config(), FakeDriver(thetas=(float("nan"),)), Outputs()))
    pacing.start()
    with pytest.raises(TiltStop):
        pacing.command(0.0)


def test_the_run_completes_after_t_end_and_the_driver_is_no_longer_stepped():
    driver = FakeDriver()
    loop = PlantLoop(config(**{"simulation.t_end": 0.03}), driver, Outputs())
    pacing = LockstepPacing(loop)
    pacing.start()
    for _ in range(5):
        pacing.command(0.0)
    assert len(driver.commands) == 3 and loop.k == 3 and not loop.running


def test_the_watchdog_turns_the_motor_off_without_u_and_back_on_when_u_returns():
    clock = FakeClock()
    driver = FakeDriver()
    loop, pacing, outputs, schedule = realtime(driver, clock, config(**{"plant.on_command_loss": "motor_off"}))
    # u = 2 at tick 0 and 1, then silence until tick 12, then u = 3
    run_ticks(pacing, schedule, 15, lambda k: (2.0 if k < 2 else 3.0, clock()) if k < 2 or k >= 12 else None)
    # command_timeout 50 ms: ticks 2-6 still apply the last u, 7-11 (> 50 ms after 10 ms) apply 0
    assert driver.commands[:7] == [2.0] * 7
    assert driver.commands[7:12] == [0.0] * 5 and driver.commands[12:] == [3.0] * 3
    assert loop.watchdog_trips == 1 and not loop.motor_off


def test_there_is_no_u_before_the_first_command_arrives():
    clock = FakeClock()
    driver = FakeDriver()
    loop, pacing, _, schedule = realtime(driver, clock)
    run_ticks(pacing, schedule, 3)
    assert driver.commands == [0.0, 0.0, 0.0] and loop.watchdog_trips == 0     # never had a u: no trip


def test_a_tick_without_a_fresh_u_is_a_late_control_and_the_hook_sees_its_time():
    clock = FakeClock()
    seen = []

    class Loop(PlantLoop):
        def late_control(self, now_ns):
            seen.append(now_ns)
            super().late_control(now_ns)

    outputs = Outputs()
    loop = Loop(config(), FakeDriver(), outputs)
    pacing = RealtimePacing(loop, clock_ns=clock, wall_clock_ns=clock)
    pacing.start()
    schedule = PeriodicSchedule(10 * MS, 0, clock=clock, sleep_until=clock.sleep_until)
    schedule.start(0)
    run_ticks(pacing, schedule, 4, lambda k: (1.0, clock() + 1) if k != 2 else None)
    assert loop.late_controls == 1 and seen == [20 * MS]


def test_the_motor_off_hook_decides_what_the_watchdog_applies():
    clock = FakeClock()

    class Loop(PlantLoop):
        def motor_off_command(self, now_s):
            return -0.25                  # e.g. a fallback stabiliser's command

    driver = FakeDriver()
    loop = Loop(config(), driver, Outputs())
    pacing = RealtimePacing(loop, clock_ns=clock, wall_clock_ns=clock)
    pacing.start()
    schedule = PeriodicSchedule(10 * MS, 0, clock=clock, sleep_until=clock.sleep_until)
    schedule.start(0)
    run_ticks(pacing, schedule, 2)
    assert driver.commands == [-0.25, -0.25]


def test_a_stall_is_skipped_never_replayed_and_the_plants_absence_is_not_the_controllers_silence():
    clock = FakeClock()
    driver = FakeDriver()
    loop, pacing, outputs, schedule = realtime(driver, clock)
    run_ticks(pacing, schedule, 2, lambda k: (1.0, clock()))
    clock.now += 200 * MS                         # this process was away: 19 deadlines passed unserved
    run_ticks(pacing, schedule, 1)
    assert loop.missed_steps == 19 and loop.stalls_at == [(clock.now, 19)]
    assert len(driver.commands) == 3 and driver.commands[-1] == 1.0     # one step, the last u: not motor off
    assert loop.watchdog_trips == 0


def test_a_failed_driver_step_is_counted_publishes_nothing_and_the_loop_goes_on():
    clock = FakeClock()
    driver = FakeDriver(fail_at={1})
    loop, pacing, outputs, schedule = realtime(driver, clock)
    run_ticks(pacing, schedule, 3, lambda k: (1.0, clock()))
    assert loop.driver_failures == 1 and loop.k == 2 and len(outputs.of("measurement")) == 2


def test_real_time_stamps_are_the_deadlines_in_ros_time_and_the_latency_counts_from_the_publication():
    clock = FakeClock()
    loop, pacing, outputs, schedule = realtime(FakeDriver(), clock)
    # each u 0.3 ms after the previous tick's publication (taken at the next tick)
    run_ticks(pacing, schedule, 3, lambda k: (1.0, clock() - 10 * MS + 300_000 if k else clock()))
    assert [stamp for _, stamp in outputs.of("measurement")] == [1_000 * MS + k * 10 * MS for k in range(3)]
    assert [entry[0] for entry in outputs.sent[:2]] == ["measurement", "theta"]     # the controller's input first
    assert loop.latencies_us.percentiles((100,)) == {"p100": 310.0}       # 10 µs bins: the bin's upper edge


def test_the_run_method_runs_to_completion_on_the_schedule():
    clock = FakeClock()
    driver = FakeDriver()
    cfg = config(**{"simulation.t_end": 0.05})
    loop = PlantLoop(cfg, driver, Outputs())
    pacing = RealtimePacing(loop, clock_ns=clock, wall_clock_ns=clock)
    pacing.start()
    pacing.run(PeriodicSchedule(10 * MS, 0, clock=clock, sleep_until=clock.sleep_until))
    assert loop.k == 5 and not loop.running


def test_each_mode_has_its_pacing():
    from deadzone_es_ros.core.topology import MODES

    assert set(PACINGS) == set(MODES)


# -- the simulated driver and loading ------------------------------------------------------------
def test_the_simulated_driver_is_the_wheel_plant_bit_for_bit_prepared_or_not():
    from deadzone_es_ros.core.loop import build_plant

    cfg = build_config({"plant.model": "physical"})
    reference = build_plant(cfg)
    plain, prepared = SimulatedDriver(cfg), SimulatedDriver(cfg)
    assert prepared.can_prepare
    for u in (0.0, 1.5, 3.7, -25.0, 30.0, -2.1):
        applied, y, theta = reference.step(np.array([u]))
        prepared.prepare()
        for sample in (plain.step(u), prepared.step(u)):
            assert sample.y == tuple(float(v) for v in y[0]) and sample.theta == float(theta[0])
            assert sample.u_applied == float(applied[0])


def test_plant_driver_loads_a_factory_from_a_file_with_its_options(tmp_path):
    path = tmp_path / "my_robot.py"
    path.write_text(textwrap.dedent("""
        from deadzone_es_ros.core.driver import DriverSample

        class Robot:
            def __init__(self, options):
                self.options = options
                self.output_names = ("x", "x_dot", "theta", "theta_dot")
            def step(self, u):
                return DriverSample((0.0,) * 4, 0.0, None)
            def close(self):
                pass

        def make(config, options):
            return Robot(options)
        """))
    cfg = build_config({"plant.driver": f"{path}:make", "plant.driver_options": "port=/dev/ttyACM0, baud=115200"})
    driver = load_driver(cfg, outputs=4)
    assert driver.options == {"port": "/dev/ttyACM0", "baud": "115200"}


def test_plant_driver_loads_a_factory_from_a_module():
    cfg = build_config({"plant.driver": "deadzone_es_ros.core.driver:SimulatedDriver"})
    assert load_driver(cfg).output_names == SimulatedDriver(cfg).output_names


@pytest.mark.parametrize("spec, options, message", [
    ("nowhere.py:make", "", "no such file 'nowhere.py'"),
    ("deadzone_es_ros.no_such_module:make", "", "importing 'deadzone_es_ros.no_such_module' failed"),
    ("deadzone_es_ros.core.driver:no_factory", "", "has no callable 'no_factory'"),
    ("just-a-word", "", "is neither 'simulated'"),
    ("simulated", "port", "'port' is not key=value"),
    ("simulated", "a=1", "the simulated driver takes no options"),
    ("deadzone_es_ros.core.driver:parse_options", "", "failed to start"),
    ("deadzone_es_ros.core.errors:ConfigError", "", "which has no step()"),
])
def test_a_driver_that_cannot_be_loaded_is_one_line(spec, options, message):
    cfg = build_config({"plant.driver": spec, "plant.driver_options": options})
    with pytest.raises(ConfigError) as error:
        load_driver(cfg)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_a_driver_with_other_outputs_than_the_model_is_refused(tmp_path):
    path = tmp_path / "two.py"
    path.write_text("from tests.test_plant_loop import FakeDriver\ndef make(config, options):\n"
                    "    return FakeDriver()\n")
    cfg = build_config({"plant.driver": f"{path}:make"})
    with pytest.raises(ConfigError, match="has 2 outputs"):
        load_driver(cfg, outputs=4)


def test_driver_options_parse_as_key_value_pairs():
    assert parse_options(" a=1 , b = two,") == {"a": "1", "b": "two"}
    with pytest.raises(ConfigError, match="given twice"):
        parse_options("a=1,a=2")


def test_the_plant_node_refuses_a_driver_it_cannot_load_in_one_line_with_status_2(tmp_path):
    import os
    import subprocess
    import sys

    from tests.paths import ros_domain

    env = {**os.environ, "ROS_DOMAIN_ID": str(ros_domain(61)), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    done = subprocess.run([sys.executable, "-m", "deadzone_es_ros.ros.nodes.plant", "--ros-args",
                           "-p", f"plant.driver:={tmp_path}/nowhere.py:make"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert errors == [f"plant: error: parameter 'plant.driver': no such file '{tmp_path}/nowhere.py'"], done.stderr
    assert "Traceback" not in done.stderr
