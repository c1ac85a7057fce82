"""``deadzone-es run``: the graph's JSON summary has simulate's keys and values, plus mode and topics."""

import json
import subprocess
import sys

import pytest

from deadzone_es_ros.io.parameter_files import load_config
from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.core.summary import SUMMARY_KEYS
from deadzone_es_ros.cli.verbs.simulate import run_summary
from tests.paths import PHYSICAL


def test_run_verb_lockstep_summary_equals_simulate_and_reports_topic_rates(tmp_path):
    out = tmp_path / "out"
    # 30 s (3000 steps): long enough for at least one 2 s progress line on a fast graph
    cmd = [sys.executable, "-m", "deadzone_es_ros.cli", "run", "--config", PHYSICAL, "--t-end", "30",
           "--es-start", "10", "--json", str(tmp_path / "run.json"), "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((tmp_path / "run.json").read_text())
    expected = run_summary(simulate(load_config([PHYSICAL], **{"simulation.t_end": 30.0,
                                                                "extremum_seeker.start_time": 10.0})))
    assert expected["convergence_time_s"] is not None
    for key in SUMMARY_KEYS:
        assert key in summary
        if key != "wall_time_s":
            assert summary[key] == expected[key], key
    assert summary["mode"] == "lockstep"
    assert summary["topics"]["/theta"]["count"] == 3000
    assert summary["topics"]["/theta"]["rate_hz"] == pytest.approx(100.0, rel=0.005)   # in simulated time
    assert summary["topics"]["/delta_hat"]["count"] == 3000
    assert (out / "run.png").stat().st_size > 10000
    assert "delta_hat =" in done.stderr                # progress lines on stderr


def test_run_verb_rejects_a_bad_override_before_starting_any_node(tmp_path):
    cmd = [sys.executable, "-m", "deadzone_es_ros.cli", "run", "--config", PHYSICAL, "--K", "-1"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "extremum_seeker.gain" in done.stderr and "Traceback" not in done.stderr
