"""The recorder on a full disk (a 1 MB tmpfs): it says so in one line the moment it happens,
exits 1 with the flushed part of the bag readable, and the graph runs on to its end."""

import os
import shutil
import subprocess

import pytest

from tests.paths import PHYSICAL

pytestmark = pytest.mark.graph


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a 1 MB tmpfs")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("this OS does not allow mounting a tmpfs here")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_full_disk_stops_the_recorder_at_once_and_the_graph_goes_on(small_disk, tmp_path):
    from deadzone_es_ros.io.bag import BagReader
    from deadzone_es_ros.ros.orchestration.graph import Graph

    notices = []
    bag = small_disk / "bag"
    with Graph([PHYSICAL], {"simulation.t_end": 40.0}, mode="lockstep", record_bag=str(bag),
               log_dir=str(tmp_path / "logs"), match_timeout=60.0) as graph:
        reason = graph.run(timeout=900, stall_s=60, notice=notices.append)
        result = graph.stop()
    assert reason == "done", (reason, graph.log_tails())
    assert {n: c for n, c in result.exit_codes.items() if n != "recorder"} == \
        {"plant": 0, "controller": 0, "extremum_seeker": 0}
    assert result.exit_codes["recorder"] == 1
    log = result.logs["recorder"]
    assert "Traceback" not in log and log.count("recorder: error: writing bag") == 1, log
    assert len(notices) == 1 and notices[0].startswith("recorder exited 1, the graph goes on"), notices
    reader = BagReader(bag)
    assert sum(info.count for info in reader.topics().values()) > 0 and reader.truncation is not None



def test_run_on_a_full_disk_says_its_summary_covers_the_recorded_steps_only(small_disk, tmp_path):
    """``deadzone-es run --record`` reads its summary from the bag: when the recording stopped
    early, the summary says so (stopped_reason) instead of passing for the whole run."""
    import json
    import sys

    bag = small_disk / "bag"
    done = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "run", "--t-end", "40", "--record", str(bag),
                           "--json", str(tmp_path / "r.json"), "--log-dir", str(tmp_path / "logs")],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    summary = json.loads((tmp_path / "r.json").read_text())
    assert summary["steps"] < 4000 and summary["exit_codes"]["recorder"] == 1
    assert summary["stopped_reason"].startswith("the recording ended early"), summary["stopped_reason"]

CLOSE_ON_A_FULL_DISK = r"""
import json, os, resource, sys
import rclpy
from rclpy.signals import SignalHandlerOptions
from deadzone_es_ros.ros.intra_process import IntraProcessBus
from deadzone_es_ros.ros.nodes.plant import PlantNode
from deadzone_es_ros.ros.nodes.recorder import Recorder

params, bag = sys.argv[1], sys.argv[2]
rclpy.init(args=["--ros-args", "--params-file", params], domain_id=int(os.environ["ROS_DOMAIN_ID"]),
           signal_handler_options=SignalHandlerOptions.NO)
bus = IntraProcessBus(("plant", "controller", "extremum_seeker"))
plant = PlantNode(intra_process=bus)
recorder = Recorder(intra_process=bus, bag_path=bag, sim_time=True)
plant.running = True
plant.publish_clock(0)
for _ in range(20):
    plant.step(0.0)
recorder.bag.flush()
size = os.path.getsize(os.path.join(bag, recorder.bag.file_name))
resource.setrlimit(resource.RLIMIT_FSIZE, (size, resource.RLIM_INFINITY))   # the disk is full from here
recorder.finish()                      # the container's stop: must not raise
print(json.dumps(recorder.report()))
"""


def test_a_composed_recorder_whose_bag_cannot_be_closed_reports_the_failure(tmp_path):
    """The disk fills after the last flush: closing the bag fails (the container's stop). The
    recorder says so in one line and its report carries the failure (the graph's exit code 1 for
    it), the flushed part stays readable. A file-size limit stands in for the full disk, in a
    process of its own (CPython ignores SIGXFSZ: the write fails with EFBIG, as ENOSPC would)."""
    import json
    import sys

    from deadzone_es_ros.io.bag import BagReader

    bag = tmp_path / "bag"
    done = subprocess.run([sys.executable, "-c", CLOSE_ON_A_FULL_DISK, str(PHYSICAL), str(bag)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    failure = json.loads(done.stdout.splitlines()[-1])["failure"]
    assert failure and failure.startswith(f"closing bag '{bag}' failed"), failure
    assert done.stderr.count("recorder: error: closing bag") == 1, done.stderr
    reader = BagReader(bag)
    assert reader.topics()["/theta"].count == 20 and reader.truncation is not None
