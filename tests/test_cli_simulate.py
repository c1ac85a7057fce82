"""``deadzone-es simulate``: series, PNG and JSON summary of one offline run."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from .paths import PHYSICAL, ROOT


def _simulate(tmp_path, *args):
    out = tmp_path / "out"
    summary = tmp_path / "summary.json"
    proc = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "simulate", "--config", PHYSICAL,
                           "--out", str(out), "--json", str(summary), *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(summary.read_text())


def test_simulate_writes_series_png_and_a_summary_with_the_documented_keys(tmp_path):
    out, summary = _simulate(tmp_path, "--t-end", "300", "--es-start", "200")
    for key in ("delta_hat_final", "theta_amplitude_initial", "cost_initial", "cost_final",
                "convergence_time_s", "steps", "wall_time_s"):
        assert key in summary
    assert summary["steps"] == 30_000
    assert summary["theta_amplitude_initial"] == pytest.approx(0.094, abs=0.002)
    png = (out / "run.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    with open(out / "series.csv", encoding="utf-8") as handle:
        header = handle.readline().strip()
    assert header == "t,theta,u,delta,delta_hat,cost,gradient"
    columns = header.split(",")
    series = np.loadtxt(out / "series.csv", delimiter=",", skiprows=1)
    assert series.shape == (summary["steps"], len(columns))                  # one row per step
    assert np.array_equal(series[:, 0], np.arange(summary["steps"]) * 0.01)  # t_k = k Ts
    assert series[-1, columns.index("delta_hat")] == summary["delta_hat_final"]


def test_es_start_minus_one_keeps_delta_hat_fixed_and_reports_no_convergence(tmp_path):
    _, summary = _simulate(tmp_path, "--t-end", "50", "--es-start", "-1", "--delta-hat0", "1.0")
    assert summary["delta_hat_final"] == 1.0
    assert summary["convergence_time_s"] is None
    assert summary["cost_initial"] == summary["cost_final"]


def test_thesis_run_summary_reports_convergence(tmp_path):
    _, summary = _simulate(tmp_path, "--t-end", "1000", "--es-start", "200")
    assert 2.0 <= summary["delta_hat_final"] <= 2.2
    assert summary["cost_initial"] / summary["cost_final"] >= 100
    assert 0 < summary["convergence_time_s"] < 800


def test_reproduce_prints_the_measured_table_with_the_thesis_rows():
    proc = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "reproduce"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0] == "| where | thesis | measured |"
    assert all(line.count("|") == 4 for line in lines)          # one row each, no stray pipes
    k3 = next(line for line in lines if line.startswith("| §4.4.2 physical, K = 3 |"))
    assert 2.0 <= float(re.search(r"δ̂ → ([0-9.]+)", k3).group(1)) <= 2.2
