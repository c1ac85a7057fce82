"""``deadzone-es run --plant external``: the controller, the seeker and the recorder in real time
against a plant that is already running (here the simulated plant, started by hand as the robot
is), with the same summary, bag and plot as a full graph; the run stops its own nodes only."""

import json
import os
import subprocess
import sys

import pytest

from tests.paths import DEADLINE_S, PHYSICAL, ROOT

pytestmark = pytest.mark.graph


def _run_verb(*flags, timeout=600):
    return subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "run", "--config", PHYSICAL, *flags],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def robot(tmp_path):
    """The simulated plant in real time, started on its own (as a robot's driver is)."""
    from deadzone_es_ros.ros.orchestration.graph import find_executable

    log = open(tmp_path / "robot.log", "w")
    proc = subprocess.Popen([find_executable("plant"), "--ros-args", "--params-file", PHYSICAL,
                             "-p", "mode:=realtime", "-p", "observers:=1", "-p", "command_timeout:=1.0"],
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    yield proc
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(DEADLINE_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    log.close()


def test_run_against_a_running_plant_gives_the_summary_bag_and_plot(robot, tmp_path):
    bag, out = str(tmp_path / "bag"), str(tmp_path / "out")
    done = _run_verb("--plant", "external", "--t-end", "5", "--es-start", "1", "--record", bag, "--out", out)
    assert done.returncode == 0, done.stdout + done.stderr + (tmp_path / "robot.log").read_text()
    summary = json.loads(done.stdout)
    assert summary["plant"] == "external" and summary["mode"] == "realtime"
    assert summary["stopped_reason"] is None and summary["steps"] > 0
    assert set(summary["exit_codes"]) == {"controller", "extremum_seeker", "recorder"}
    assert summary["exit_codes"] == {"controller": 0, "extremum_seeker": 0, "recorder": 0}
    assert os.path.getsize(os.path.join(out, "run.png")) > 0
    from deadzone_es_ros.io.recorded_run import load_recorded_run

    run = load_recorded_run(bag)
    assert len(run.signals["theta"]) > 0 and len(run.signals["u"]) > 0
    # the run stopped its own nodes, not the robot: it went on until its watchdog turned the motor
    # off, and then it may have fallen (tilt stop, status 3), as a robot without its controller does
    assert robot.poll() in (None, 3)


def test_run_against_no_running_plant_says_what_it_waited_for(tmp_path):
    done = _run_verb("--plant", "external", "--t-end", "5", "--match-timeout", "3", "--namespace", "/no_robot_here",
                     "--log-dir", str(tmp_path / "logs"))
    assert done.returncode == 2, done.stderr
    assert "/measurement: a publisher (the running plant)" in done.stderr


@pytest.mark.parametrize("flags, message", [(["--mode", "lockstep"], "--plant external runs in real time"),
                                            (["--compose"], "with --plant external there is no plant to start")])
def test_run_against_a_running_plant_refuses_lockstep_and_compose(flags, message):
    done = _run_verb("--plant", "external", *flags, timeout=120)
    assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1
