"""The machine probe next to the real-time graph, and how bench graph ties late controls to its stalls."""

import json
import subprocess
import sys

from deadzone_es_ros.benchmarks.graph import on_stalls
from deadzone_es_ros.benchmarks.machine_probe import probe


def test_the_probe_measures_each_wake_up_keeps_the_stalls_and_never_replays_missed_periods():
    """A fake clock: the sleeper returns as late as the script says (no real time involved)."""
    ms = 1_000_000
    late_by = iter([10_000, 20_000, 5 * ms, 30_000, 1_500_000, 40_000])
    clock = {"now": 0}
    asked = []

    def sleep_until(deadline):
        asked.append(deadline)
        clock["now"] = deadline + next(late_by)

    found = probe(0, period_ns=ms, stall_ns=ms, stop=lambda: len(asked) == 6,
                  clock=lambda: clock["now"], sleep_until=sleep_until)
    assert found["lateness_us"]["n"] == 6 and found["lateness_us"]["max"] == 5000.0
    assert found["stalls"] == [(3 * ms, 5 * ms), (10 * ms, 1_500_000)] and found["stall_count"] == 2
    # after the 5 ms stall at the deadline 3 ms it waits for 9 ms, the first deadline after 8 ms
    assert asked == [1 * ms, 2 * ms, 3 * ms, 9 * ms, 10 * ms, 12 * ms]


def test_a_late_control_counts_as_on_a_stall_only_when_a_stall_overlaps_the_20_ms_before_it():
    machine = {0: {"stalls": [(1_000_000_000, 9_000_000)], "fifo_priority": 99},    # 1.000–1.009 s
               1: {"stalls": [], "fifo_priority": 99}}
    plant = {"late_at_ns": [1_005_000_000, 1_025_000_000, 1_030_000_000, 2_000_000_000],
             "stalls_at": [(1_009_000_000, 1)]}
    assert on_stalls(plant, machine) == {"late": 4, "late_kept": 4, "late_on_stalls": 2, "plant_stalls": 1,
                                         "plant_stalls_on_stalls": 1}
    assert on_stalls({**plant, "late_controls": 1500}, machine)["late"] == 1500      # more than it timed
    assert on_stalls({}, machine) is None
    assert on_stalls(plant, {0: {"error": "no result (exit 1)"}}) is None            # no probe: no claim
    # a probe refused SCHED_FIFO sees ordinary preemption as "stalls": no claim either
    assert on_stalls(plant, {cpu: {**m, "fifo_priority": None} for cpu, m in machine.items()}) is None


def test_the_probe_takes_the_highest_fifo_priority_the_os_grants(monkeypatch):
    """An rtprio limit below the top (here: nothing above 95 granted) still gives a FIFO probe."""
    import gc
    import os

    from deadzone_es_ros.benchmarks import machine_probe

    asked = []

    def capped(pid, policy, param):
        asked.append(param.sched_priority)
        if param.sched_priority > 95:
            raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", capped)
    monkeypatch.setattr(os, "sched_setaffinity", lambda pid, cpus: None)     # this test process stays as it is
    try:
        setup, priority = machine_probe.configure_probe(0)
    finally:
        gc.enable()
    top = os.sched_get_priority_max(os.SCHED_FIFO)
    assert priority == 95 and asked == list(range(top, 94, -1))
    assert setup[1] == f"SCHED_FIFO 95 (the highest granted; top {top})"

    monkeypatch.setattr(os, "sched_setscheduler", lambda *a: (_ for _ in ()).throw(PermissionError(1, "no")))
    try:
        setup, priority = machine_probe.configure_probe(0)
    finally:
        gc.enable()
    assert priority is None and setup[1].startswith("normal priority (SCHED_FIFO refused")


def test_a_probe_stops_cleanly_when_the_benchmark_that_started_it_is_killed(tmp_path):
    import os
    import signal

    from tests.paths import wait_for

    script = ("import sys, time\n"
              "from deadzone_es_ros.benchmarks.graph import start_machine_probes\n"
              "probes = start_machine_probes(sys.argv[1], 7300.0)\n"
              "print(' '.join(str(proc.pid) for proc, _ in probes.values()), flush=True)\n"
              "time.sleep(600)\n")
    bench = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    pids = [int(pid) for pid in bench.stdout.readline().split()]
    assert pids
    wait_for(lambda: all(b"machine_probe" in _cmdline(pid) for pid in pids), timeout=60, what="probes running")
    bench.send_signal(signal.SIGKILL)
    bench.wait()

    def gone(pid):
        try:
            with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
                return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
        except OSError:
            return True

    try:
        wait_for(lambda: all(map(gone, pids)), timeout=60, what="the probes gone with their benchmark")
    finally:
        for pid in pids:
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)
    written = sorted(path.name for path in tmp_path.glob("probe*.json"))     # each stopped by SIGTERM, cleanly
    assert len(written) == len(pids), written


def _cmdline(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read()
    except OSError:
        return b""


def test_the_probe_refuses_bad_arguments_in_one_line_with_status_2(tmp_path):
    done = subprocess.run([sys.executable, "-m", "deadzone_es_ros.benchmarks.machine_probe", "--cpu", "-1",
                           "--out", str(tmp_path / "p.json")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_probe_writes_its_result_when_signalled(tmp_path):
    import signal
    import time

    out = tmp_path / "p.json"
    import os

    cpu = min(os.sched_getaffinity(0))
    proc = subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.benchmarks.machine_probe", "--cpu", str(cpu),
                             "--out", str(out)], stderr=subprocess.PIPE, text=True)
    ready = proc.stderr.readline()            # its handlers are installed before it says so
    assert f"machine_probe: CPU {cpu}" in ready, ready
    time.sleep(0.2)                           # a few wake-ups (not a timing assertion)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    found = json.loads(out.read_text())
    assert found["cpu"] == cpu and found["setup"][0] == f"pinned to CPU {cpu}"
    assert found["fifo_priority"] is None or found["setup"][1].startswith(f"SCHED_FIFO {found['fifo_priority']}")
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
