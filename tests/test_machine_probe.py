"""The machine probe next to the real-time graph, and how bench graph ties late controls to its stalls."""

import json
import subprocess
import sys

from deadzone_es_ros.benchmarks.graph import on_stalls
from deadzone_es_ros.benchmarks.machine_probe import probe


def test_the_probe_counts_every_wake_up_and_keeps_only_stalls_beyond_its_threshold():
    wakeups = iter(range(50))
    found = probe(0, period_ns=1_000_000, stall_ns=1_000_000, stop=lambda: next(wakeups, None) is None)
    assert found["lateness_us"]["n"] == 50
    assert found["stall_count"] == len(found["stalls"])
    assert all(late > 1_000_000 for _, late in found["stalls"])
    assert found["lateness_us"]["max"] >= found["lateness_us"]["p50"] >= 0


def test_a_late_control_counts_as_on_a_stall_only_when_a_stall_overlaps_the_period_before_it():
    machine = {0: {"stalls": [(1_000_000_000, 9_000_000)]}, 1: {"stalls": []}}     # 1.000–1.009 s
    plant = {"late_at_ns": [1_005_000_000, 1_025_000_000, 1_030_000_000, 2_000_000_000],
             "stalls_at": [(1_009_000_000, 1)]}
    assert on_stalls(plant, machine) == {"late": 4, "late_on_stalls": 2, "plant_stalls": 1,
                                         "plant_stalls_on_stalls": 1}
    assert on_stalls({}, machine) is None


def test_the_probe_refuses_bad_arguments_in_one_line_with_status_2(tmp_path):
    done = subprocess.run([sys.executable, "-m", "deadzone_es_ros.benchmarks.machine_probe", "--cpu", "-1",
                           "--out", str(tmp_path / "p.json")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_probe_writes_its_result_when_signalled(tmp_path):
    import signal
    import time

    out = tmp_path / "p.json"
    proc = subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.benchmarks.machine_probe", "--cpu", "0",
                             "--out", str(out)], stderr=subprocess.PIPE, text=True)
    ready = proc.stderr.readline()            # its handlers are installed before it says so
    assert "machine_probe: CPU 0" in ready, ready
    time.sleep(0.2)                           # a few wake-ups (not a timing assertion)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    found = json.loads(out.read_text())
    assert found["cpu"] == 0 and found["setup"][0] == "pinned to CPU 0"
    assert set(found["lateness_us"]) >= {"p50", "p99", "max", "n"} and found["stall_count"] == len(found["stalls"])


def test_the_histogram_png_draws_the_seeker_and_the_machine_probes_next_to_the_plant(tmp_path):
    import numpy as np

    from deadzone_es_ros.benchmarks.graph import write_histogram
    from deadzone_es_ros.core.summary import Histogram

    def sparse(*values):
        hist = Histogram(width=1.0, bins=100_000)
        for v in values:
            hist.add(v)
        return hist.sparse()

    rt = {"seconds": 1.0, "theta_messages": 3, "recorder": True, "late_controls": 0, "missed_steps": 0,
          "_theta_jitter_samples_us": np.array([10.0, 20.0, 9000.0]),
          "_plant_histograms": {"send_period_jitter_us": sparse(5, 6), "tick_lateness_us": sparse(1, 2),
                                "control_latency_us": sparse(500, 600)},
          "_seeker_histogram": sparse(50, 60), "_machine_histograms": {0: sparse(54, 7000), 1: sparse(60)}}
    assert sparse(3.5, 3.5, 7)["bins"] == {"3": 2, "7": 1}
    path = tmp_path / "rt.png"
    write_histogram(str(path), rt)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
