"""``deadzone-es check-driver`` against running drivers: the simulated plant (real time) passes
every row; drivers broken on purpose (tests/broken_plants.py: no u_applied, 50 Hz, no watchdog)
fail the row that names their fault; another /u publisher is refused. And the rows' own rules
(core/driver_check.py) on synthetic records."""

import subprocess
import sys

import math

import numpy as np
import pytest

from deadzone_es_ros.core import driver_check as dc
from tests.paths import DEADLINE_S, PHYSICAL, ROOT, wait_for


# -- the rows' rules (ROS-free) -------------------------------------------------------------------
def test_the_step_row_finds_the_lag_at_which_the_applied_input_follows():
    rng = np.random.default_rng(0)
    sent = np.repeat(np.tile([3.0, -3.0], 5), 10) + 0.1 * rng.standard_normal(100)
    on_time = dc.check_step(list(sent), list(sent - 0.5 * np.sign(sent)), 3.0)
    late = dc.check_step(list(sent[1:]), list(sent[:-1] - 0.5 * np.sign(sent[:-1])), 3.0)
    assert on_time.passed and on_time.measured.startswith("lag 0")
    assert not late.passed and late.measured.startswith("lag 1")


def test_the_watchdog_row_tells_motor_off_from_a_held_input():
    times = list(np.arange(1, 101) * 0.01)
    off = dc.check_watchdog(0.0, times, [1.0] * 10 + [0.0] * 90, 1.0, 0.05)
    held = dc.check_watchdog(0.0, times, [1.0] * 100, 1.0, 0.05)
    silent = dc.check_watchdog(0.0, [], [], 1.0, 0.05)
    assert off.passed and "motor off 0.110 s after the last u" in off.measured
    assert not held.passed and "no watchdog" in held.measured
    assert not silent.passed and "own clock" in silent.measured


def test_the_watchdog_row_passes_a_fallback_that_no_longer_applies_the_last_u_but_not_a_noisy_held_u():
    times = list(np.arange(1, 101) * 0.01)
    limit_cycle = [1.0] * 10 + [0.2 * math.sin(2 * math.pi * 0.6 * t) for t in times[10:]]
    fallback = dc.check_watchdog(0.0, times, limit_cycle, 1.0, 0.05)
    noisy_held = dc.check_watchdog(0.0, times, [1.0 + 0.04 * (-1) ** k for k in range(100)], 1.0, 0.05)
    assert fallback.passed and "a fallback holds the robot" in fallback.measured
    assert not noisy_held.passed and "no watchdog" in noisy_held.measured


def test_the_stamp_row_names_the_clock_of_the_stamps():
    received = [1_700_000_000_000_000_000 + k * 10_000_000 for k in range(50)]
    monotonic = [5_000_000_000 + k * 10_000_000 for k in range(50)]
    assert dc.check_stamps([r - 500_000 for r in received], received, monotonic).passed
    steady = dc.check_stamps([m - 500_000 for m in monotonic], received, monotonic)
    simulated = dc.check_stamps([k * 10_000_000 for k in range(1, 51)], received, [m + 10**12 for m in monotonic])
    assert "monotonic clock" in steady.measured and not steady.passed
    assert "simulated time" in simulated.measured and not simulated.passed
    assert "unset" in dc.check_stamps([0] * 50, received, monotonic).measured


def test_the_rate_row_tells_50_hz_from_100_hz():
    assert dc.check_rate(list(np.arange(300) * 0.01), 0.01).passed
    assert not dc.check_rate(list(np.arange(150) * 0.02), 0.01).passed


def test_the_layout_row_names_what_it_got():
    row = dc.check_layout([("phi", "theta_dot")] * 3, [(0.0, 0.0)] * 3, ("phi", "theta_dot"))
    assert not row.passed and row.measured == "2 positions [phi, theta_dot] in 3 of 3 messages"


# -- against running drivers ----------------------------------------------------------------------
def _check(capsys, *flags):
    from deadzone_es_ros.cli import main

    code = main(["check-driver", "--config", PHYSICAL, *flags])
    out, err = capsys.readouterr()
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[1] for line in out.splitlines()
            if line.startswith("| ") and not line.startswith("| row")}
    return code, rows, out, err


class _Driver:
    def __init__(self, cmd, tmp_path, name):
        self.log = tmp_path / f"{name}.log"
        with open(self.log, "w") as fh:
            self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)

    def close(self):
        if self.proc.poll() is None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(DEADLINE_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def driver(tmp_path):
    started = []

    def start(fault=None, on_command_loss="motor_off"):
        if fault is None:         # the simulated plant, in real time, as the robot
            from deadzone_es_ros.ros.orchestration.graph import find_executable

            # motor_off: once u stops u_applied goes to 0; fallback (the default): the plant's
            # stabiliser holds the robot, u_applied a small limit cycle about 0
            cmd = [find_executable("plant"), "--ros-args", "--params-file", PHYSICAL, "-p", "mode:=realtime",
                   "-p", "tilt_limit:=10.0", "-p", f"plant.on_command_loss:={on_command_loss}"]
        else:
            cmd = [sys.executable, "-m", "tests.broken_plants", "--fault", fault, "--config", PHYSICAL]
        started.append(_Driver(cmd, tmp_path, fault or "plant"))
        return started[-1]

    yield start
    for d in started:
        d.close()


@pytest.mark.graph
@pytest.mark.parametrize("on_command_loss, watchdog", [
    ("motor_off", ("motor off",)),
    # the fallback's u is mostly inside the dead-zone: u_applied ends at 0 or in a pulse of it
    ("fallback", ("motor off", "a fallback holds the robot"))])
def test_the_simulated_plant_passes_every_row(driver, capsys, on_command_loss, watchdog):
    plant = driver(on_command_loss=on_command_loss)
    code, rows, out, err = _check(capsys, "--wait", str(DEADLINE_S))
    assert code == 0, out + err + plant.log.read_text()
    assert set(rows.values()) == {"PASS"} and len(rows) == 8
    assert any(f"| watchdog | PASS | {verdict}" in out for verdict in watchdog), out
    assert "check-driver published" in out and "u itself" in out


@pytest.mark.graph
@pytest.mark.parametrize("fault, row", [("layout", "measurement layout"), ("rate", "rate"),
                                        ("no-watchdog", "watchdog")])
def test_a_broken_driver_fails_the_row_of_its_fault(driver, capsys, fault, row):
    driver(fault)
    code, rows, out, err = _check(capsys, "--wait", str(DEADLINE_S))
    assert code == 1, out + err
    assert rows[row] == "FAIL", out
    assert rows["driver found"] == "PASS" and rows["stamp clock"] == "PASS", out


@pytest.mark.graph
def test_check_driver_refuses_to_run_beside_another_u_publisher(driver, capsys):
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    driver("none")
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("other_controller", context=context, start_parameter_services=False)
    try:
        node.create_publisher(Float64, "/u", 10)
        code, rows, out, err = _check(capsys, "--wait", str(DEADLINE_S))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert code == 2 and "refusing to run: /u already has a publisher (/other_controller)" in err
    assert len(err.strip().splitlines()) == 1 and not rows


@pytest.mark.graph
def test_check_driver_without_a_driver_fails_the_first_row(capsys):
    code, rows, out, err = _check(capsys, "--wait", "1", "--namespace", "/nobody_here")
    assert code == 1 and rows == {"driver found": "FAIL"}
    assert "/nobody_here/measurement has 0 publishers" in out


@pytest.mark.parametrize("flags, message", [(["--step", "0"], "--step must be a finite number > 0"),
                                            (["--silence", "nan"], "--silence must be a finite number"),
                                            (["--namespace", "1x"], "'1x' is not a valid ROS name")])
def test_bad_flags_are_one_line_and_exit_2(capsys, flags, message):
    from deadzone_es_ros.cli import main

    try:
        code = main(["check-driver", *flags])
    except SystemExit as exc:           # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


@pytest.mark.graph
def test_the_example_udp_driver_on_a_fake_microcontroller_passes_every_row(tmp_path, capsys):
    """The example driver meets the contract seen from ROS: a node steps it at 1/Ts (its link
    failures publish nothing), the fake microcontroller runs the WHEEL model behind loopback UDP."""
    from tests.test_udp_driver import Mcu

    mcu = Mcu(watchdog_s=0.1)
    node = _Driver([sys.executable, "-m", "tests.broken_plants", "--fault", "none", "--config", PHYSICAL,
                    "--udp-port", str(mcu.port)], tmp_path, "udp_driver")
    try:
        code, rows, out, err = _check(capsys, "--wait", str(DEADLINE_S))
        status = mcu.status()
    finally:
        node.close()
        mcu.close()
    assert code == 0, out + err + node.log.read_text()
    assert set(rows.values()) == {"PASS"} and len(rows) == 8
    assert status["steps"] > 0 and status["bad_commands"] == 0
