"""``deadzone-es study`` and ``deadzone-es bench es`` on tiny inputs (offline, no ROS)."""

import json
import os

from deadzone_es_ros.cli import main
from tests.paths import ROOT

FAST = os.path.join(ROOT, "config", "fast.yaml")


def test_study_batches_k_and_writes_png_json_and_markdown(tmp_path):
    out = tmp_path / "k"
    assert main(["study", "K", "--model", "clmoesp", "--values", "1,10", "--t-end", "30",
                 "--config", FAST, "--out", str(out)]) == 0
    summary = json.loads((out / "study.json").read_text())
    assert [row["value"] for row in summary["rows"]] == [1.0, 10.0]
    assert (out / "study.png").stat().st_size > 0
    assert "| K | final δ̂ | final J |" in (out / "study.md").read_text()


def test_study_loops_over_l_and_reports_a_refused_value(tmp_path):
    out = tmp_path / "L"
    assert main(["study", "L", "--model", "physical", "--values", "1,2", "--t-end", "4",
                 "--config", FAST, "--out", str(out)]) == 0
    rows = json.loads((out / "study.json").read_text())["rows"]
    assert "refused" in rows[0] and "must exceed" in rows[0]["refused"]          # L = 1N: L > N (§3.2)
    assert rows[1]["value"] == 360 and "final_delta_hat" in rows[1]


def test_a_study_that_ends_before_the_seeker_starts_says_so_instead_of_converged_in_0_s(tmp_path, capsys):
    out = tmp_path / "early"                  # physical.yaml: ES from 200 s; the run ends at 20 s
    assert main(["study", "K", "--model", "physical", "--values", "1,3", "--t-end", "20", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "ES never started" in captured.out and "after the run's end at 20 s" in captured.out
    assert captured.err == ""
    rows = json.loads((out / "study.json").read_text())["rows"]
    assert [row["time_to_0.1_s"] for row in rows] == [None, None]
    assert all("never started" in row["note"] for row in rows)


def test_bench_es_prints_a_table_for_tiny_inputs(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "es", "--estimators", "secant,lsq", "--models", "physical", "--starts", "0",
                 "--es-time", "2", "--json", str(path)]) == 0
    printed = capsys.readouterr().out
    assert "| secant | physical |" in printed and "| lsq | physical |" in printed
    rows = json.loads(path.read_text())["rows"]
    assert {row["estimator"] for row in rows} == {"secant", "lsq"}
