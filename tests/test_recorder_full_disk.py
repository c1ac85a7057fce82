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
