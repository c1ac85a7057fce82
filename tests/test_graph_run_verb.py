"""``deadzone-es run``: the graph's JSON summary has simulate's keys and values, plus mode and topics."""

import json
import subprocess
import sys

import pytest

from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.core.summary import SUMMARY_KEYS, run_summary
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL


@pytest.mark.graph
def test_run_verb_lockstep_summary_equals_simulate_and_reports_topic_rates(tmp_path):
    out = tmp_path / "out"
    # 20 s (2000 steps), ES from 5 s: converges within the run
    cmd = [sys.executable, "-m", "deadzone_es_ros.cli", "run", "--config", PHYSICAL, "--t-end", "20",
           "--es-start", "5", "--json", str(tmp_path / "run.json"), "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((tmp_path / "run.json").read_text())
    reference = simulate(load_config([PHYSICAL], **{"simulation.t_end": 20.0, "extremum_seeker.start_time": 5.0}))
    expected = run_summary(reference.signals, reference.config, reference.wall_time_s, reference.stopped_reason)
    assert expected["convergence_time_s"] is not None
    for key in SUMMARY_KEYS:
        assert key in summary
        if key != "wall_time_s":
            assert summary[key] == expected[key], key
    assert summary["mode"] == "lockstep"
    assert summary["topics"]["/theta"]["count"] == 2000
    assert summary["topics"]["/theta"]["rate_hz"] == pytest.approx(100.0, rel=0.005)   # in simulated time
    assert summary["topics"]["/delta_hat"]["count"] == 2000
    assert (out / "run.png").stat().st_size > 10000
    assert "delta_hat =" in done.stderr                # progress lines on stderr (at least the final one)


def test_run_verb_rejects_a_bad_override_before_starting_any_node(tmp_path):
    cmd = [sys.executable, "-m", "deadzone_es_ros.cli", "run", "--config", PHYSICAL, "--K", "-1"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "extremum_seeker.gain" in done.stderr and "Traceback" not in done.stderr
