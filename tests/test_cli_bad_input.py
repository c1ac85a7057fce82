"""Bad input to any verb: one line naming the problem, exit status 2, no traceback, no lost result."""

import shutil
import subprocess
import sys

import pytest

from tests.paths import ROOT

FIXTURE = f"{ROOT}/tests/fixtures/bag_v0_1_0"


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def _one_line_exit_2(proc, *words):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    for word in words:
        assert word in proc.stderr, proc.stderr


@pytest.mark.parametrize("args, words", [
    (("simulate", "--t-end", "0.001"), ("simulation.t_end", "shorter than one sample")),
    (("simulate", "--t-end", "1e7"), ("simulation.t_end", "GiB")),
    (("simulate", "--t-end", "10", "--json", "/proc/no/such/dir/s.json"), ("--json", "cannot create")),
    (("simulate", "--t-end", "10", "--out", "/proc/no/such/dir"), ("--out", "cannot create")),
    (("run", "--t-end", "1", "--json", "/proc/no/such/dir/s.json"), ("--json",)),
    (("run", "--t-end", "1", "--record", FIXTURE), ("--record", "already exists")),
    (("replay", FIXTURE, "--rate", "nan"), ("--rate",)),
])
def test_bad_values_and_paths_are_refused_before_anything_runs(args, words):
    _one_line_exit_2(_cli(*args), *words)


def test_random_bytes_named_mcap_are_called_what_they_are(tmp_path):
    fake = tmp_path / "fake.mcap"
    fake.write_bytes(bytes(range(256)) * 20)
    _one_line_exit_2(_cli("summarize", str(fake)), "not a readable MCAP file")


def test_a_damaged_metadata_yaml_next_to_an_intact_mcap_reads_the_mcap(tmp_path):
    bag = tmp_path / "bag"
    shutil.copytree(FIXTURE, bag)
    (bag / "metadata.yaml").write_text("{{{ not yaml")
    proc = _cli("summarize", str(bag))
    assert proc.returncode == 0 and '"steps": 300' in proc.stdout, proc.stderr
    assert "warning: metadata.yaml is unreadable" in proc.stderr and "Traceback" not in proc.stderr


def test_simulate_prints_its_summary_before_it_writes_files(tmp_path):
    out = tmp_path / "out"
    proc = _cli("simulate", "--t-end", "5", "--out", str(out))
    assert proc.returncode == 0 and proc.stdout.lstrip().startswith("{") and (out / "series.csv").is_file()
