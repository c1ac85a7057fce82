"""``deadzone-es simulate`` and ``reproduce``: series, PNG and JSON summary of one offline run.

Short runs (the thesis's own 1000 s numbers are checked in test_thesis_reproduction.py)."""

import json
import re
import numpy as np
import pytest

from .cli import cli
from .paths import PHYSICAL, ROOT


def _simulate(tmp_path, *args):
    out = tmp_path / "out"
    summary = tmp_path / "summary.json"
    proc = cli("simulate", "--config", PHYSICAL, "--out", str(out), "--json", str(summary), *args, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(summary.read_text())


def test_simulate_writes_series_png_and_a_summary_with_the_documented_keys(tmp_path):
    out, summary = _simulate(tmp_path, "--t-end", "30", "--es-start", "10")
    for key in ("delta_hat_final", "theta_amplitude_initial", "cost_initial", "cost_final",
                "convergence_time_s", "steps", "wall_time_s"):
        assert key in summary
    assert summary["steps"] == 3000
    assert summary["theta_amplitude_initial"] == pytest.approx(0.094, abs=0.002)
    assert summary["convergence_time_s"] is not None and summary["cost_final"] < summary["cost_initial"]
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
    _, summary = _simulate(tmp_path, "--t-end", "20", "--es-start", "-1", "--delta-hat0", "1.0")
    assert summary["delta_hat_final"] == 1.0
    assert summary["convergence_time_s"] is None
    assert summary["cost_initial"] == summary["cost_final"]


def test_reproduce_prints_the_table_with_one_row_per_measurement(monkeypatch, capsys):
    """The verb end to end, in process, on runs a tenth of the thesis's length (fast)."""
    from deadzone_es_ros.cli import main
    from deadzone_es_ros.core import reproduction

    real = reproduction.load_config

    def tenth(base, **overrides):
        overrides["simulation.t_end"] = overrides.get("simulation.t_end", 1000.0) / 10
        if overrides.get("extremum_seeker.start_time", 0.0) > 0:
            overrides["extremum_seeker.start_time"] /= 10
        return real(base, **overrides)

    monkeypatch.setattr(reproduction, "load_config", tenth)
    assert main(["reproduce"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "| where | thesis | measured |" and lines[1] == "|---|---|---|"
    assert all(line.count("|") == 4 for line in lines)          # one row each, no stray pipes
    wheres = [line.split("|")[1].strip() for line in lines[2:]]
    for where in ("eq 4.8", "§4.3", "§4.4.1 δ̂ = 2", "§4.4.2 physical, K = 3", "Assumption 2, physical",
                  "§4.5.1 CL-MOESP δ̂ = 0", "§4.5.2 CL-MOESP, K = 3"):
        assert where in wheres, where
    k3 = next(line for line in lines if line.startswith("| §4.4.2 physical, K = 3 |"))
    assert re.search(r"δ̂ → [0-9.]+, J ", k3)
