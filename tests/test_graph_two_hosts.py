"""The graph across two hosts: the plant in one network namespace, controller, seeker and
recorder in another, joined by a veth pair with private addresses this test owns; DDS discovery
is ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` inside the namespaces only (their only link is the
veth pair, so no traffic can leave it). The lockstep loop gives the offline simulator's δ̂ bit for
bit. The namespaces and the link are removed at the end, also on failure."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.paths import DEADLINE_S, ros_domain, wait_for

pytestmark = pytest.mark.graph

BIN = os.path.dirname(sys.executable)
OVERRIDES = {"simulation.t_end": 5.0, "extremum_seeker.start_time": 1.0}


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30, check=check)


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 (ip netns) to create two network namespaces")
    tag = f"dz{os.getpid() % 100000}"
    hosts = (f"{tag}a", f"{tag}b")
    if _ip("netns", "add", hosts[0], check=False).returncode != 0:
        pytest.skip("this OS does not allow creating network namespaces here")
    try:
        _ip("netns", "add", hosts[1])
        _ip("link", "add", f"{tag}a0", "type", "veth", "peer", "name", f"{tag}b0")
        for host, address in zip(hosts, ("10.231.77.1/30", "10.231.77.2/30")):
            link = f"{host}0"
            _ip("link", "set", link, "netns", host)
            _ip("-n", host, "addr", "add", address, "dev", link)
            _ip("-n", host, "link", "set", link, "up")
            _ip("-n", host, "link", "set", "lo", "up")
            _ip("-n", host, "route", "add", "224.0.0.0/4", "dev", link)     # discovery multicast: the veth only
        yield hosts
    finally:
        for host in hosts:
            _ip("netns", "del", host, check=False)     # removes its end of the veth pair too


def test_plant_on_one_host_and_controller_seeker_on_another_match_the_offline_run(two_hosts, tmp_path):
    from deadzone_es_ros.core.simulation import simulate
    from deadzone_es_ros.io.bag import BagReader, read_float_series
    from deadzone_es_ros.io.parameter_files import load_config
    from tests.paths import PHYSICAL

    plant_host, control_host = two_hosts
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": str(ros_domain(41)),
           "PYTHONUNBUFFERED": "1", "DEADZONE_ES_PARENT_PID": str(os.getpid()),
           "DEADZONE_ES_REPORT_DIR": str(tmp_path)}
    params = ["--params-file", PHYSICAL, "-p", "observers:=1"]
    for name, value in OVERRIDES.items():
        params += ["-p", f"{name}:={value}"]
    bag = tmp_path / "bag"
    commands = {
        "plant": (plant_host, ["plant", "--ros-args", *params]),
        "controller": (control_host, ["controller", "--ros-args", *params, "-p", "use_sim_time:=true"]),
        "extremum_seeker": (control_host, ["extremum_seeker", "--ros-args", *params, "-p", "use_sim_time:=true"]),
        "recorder": (control_host, ["recorder", "--ros-args", "-p", f"bag_path:={bag}", "-p", "use_sim_time:=true"]),
    }
    logs, procs = {}, {}
    try:
        for name, (host, cmd) in commands.items():
            logs[name] = open(tmp_path / f"{name}.log", "w")
            procs[name] = subprocess.Popen(
                ["ip", "netns", "exec", host, "env", *[f"{k}={v}" for k, v in env.items()],
                 os.path.join(BIN, cmd[0]), *cmd[1:]], stdout=logs[name], stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, start_new_session=True)
        plant_log = tmp_path / "plant.log"
        wait_for(lambda: "experiment complete" in plant_log.read_text() or procs["plant"].poll() is not None,
                 timeout=DEADLINE_S * 4, what="the plant completing its lockstep run across the veth link")
        assert "experiment complete after 500 steps" in plant_log.read_text(), plant_log.read_text()
        # the publishers stay up until the recorder has everything (a loaded host lets it lag)
        progress = tmp_path / "recorder.progress.json"

        def recorded_all():
            try:
                counts = json.loads(progress.read_text())
            except (OSError, ValueError):
                return False
            return counts.get("/theta", 0) >= 500 and counts.get("/delta_hat", 0) >= 500
        wait_for(recorded_all, timeout=DEADLINE_S * 4, what="the recorder receiving all 500 steps")
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        deadline = time.monotonic() + DEADLINE_S * 2
        for proc in procs.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        for handle in logs.values():
            handle.close()
    reference = simulate(load_config([PHYSICAL], **OVERRIDES))
    recorded = read_float_series(BagReader(bag), ["/theta", "/delta_hat"])
    assert np.array_equal(np.asarray(recorded["/delta_hat"][:reference.steps]), reference["delta_hat"])
    assert np.array_equal(np.asarray(recorded["/theta"][:reference.steps]), reference["theta"])
