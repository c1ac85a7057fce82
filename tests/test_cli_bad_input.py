"""Bad input to any verb: one line naming the problem, exit status 2, no traceback, no lost result."""

import shutil
import subprocess
import sys

import pytest

from tests.cli import cli
from tests.paths import ROOT

FIXTURE = f"{ROOT}/tests/fixtures/bag_v0_1_0"


def _cli(*args, cwd=None):
    """The verb in this process (tests/cli.py): a traceback would fail the test as it escapes."""
    return cli(*args, cwd=cwd)


def _one_line_exit_2(proc, *words, code=2):
    assert proc.returncode == code, (proc.returncode, proc.stderr)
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
    (("replay", FIXTURE, "--rate", "1e-300"), ("--rate", "[0.001, 1000]")),       # it never ended
    (("params", "--node", "a: b"), ("--node", "not a node name")),                # it printed a file that does not parse
    (("bench", "restart", "--repeats", "0"), ("--repeats",)),
    (("bench", "restart", "--nodes", "plant,bogus"), ("--nodes", "bogus")),
    (("bench", "restart", "--json", "/proc/no/such/dir/r.json"), ("--json",)),
    (("bench", "controller-kill", "--runs", "0"), ("--runs",)),
    (("bench", "controller-kill", "--json", "/proc/no/such/dir/r.json"), ("--json",)),
    (("bench", "graph", "--realtime-only", "--probe-period-us", "5"), ("--probe-period-us",)),
    (("run", "--t-end", "1", "--namespace", "bad ns"), ("--namespace", "'bad ns' is not a valid ROS name")),
    (("run", "--t-end", "1", "--log-dir", "/etc/passwd/x"), ("--log-dir", "Not a directory")),
    (("monitor", "hz", "--namespace", "1robot", "theta"), ("--namespace", "'1robot'")),
    (("simulate", "--t-end", "abc"), ("--t-end", "invalid float value")),      # argparse's own errors: one line too
])
def test_bad_values_and_paths_are_refused_before_anything_runs(args, words):
    _one_line_exit_2(_cli(*args), *words)


@pytest.fixture
def a_file(tmp_path):
    """A plain file where a directory is expected."""
    path = tmp_path / "a_file"
    path.write_text("not a directory\n")
    return path


@pytest.mark.parametrize("args, words", [
    # output paths: under a plain file, inside /proc, a directory where a file is expected
    (("plot", FIXTURE, "--out", "{file}/run.png"), ("--out", "cannot create directory")),
    (("plot", FIXTURE, "--out", "/proc/no/such/dir/run.png"), ("--out", "cannot create")),
    (("plot", FIXTURE, "--out", "{tmp}"), ("--out", "is a directory")),
    (("summarize", FIXTURE, "--json", "{file}/s.json"), ("--json", "cannot create directory")),
    (("summarize", FIXTURE, "--json", "{tmp}"), ("--json", "is a directory")),
    (("identify", FIXTURE, "--out", "{file}/m.yaml"), ("--out", "cannot create directory")),
    (("identify", FIXTURE, "--out", "{tmp}/m.yaml", "--plot", "{file}/i.png"), ("--plot",)),
    (("identify", FIXTURE, "--out", "{tmp}/m.yaml", "--json", "/proc/no/such/i.json"), ("--json",)),
    (("study", "K", "--out", "{file}", "--t-end", "1"), ("--out", "cannot create directory")),
    (("study", "K", "--out", "{file}/d", "--t-end", "1"), ("--out",)),
    # numbers: NaN, negative, not a number
    (("identify", FIXTURE, "--out", "{tmp}/m.yaml", "--order", "-1"), ("--order",)),
    (("identify", FIXTURE, "--out", "{tmp}/m.yaml", "--horizon", "nan"), ("--horizon",)),
    (("identify", FIXTURE, "--out", "{tmp}/m.yaml", "--validate", "nan"), ("--validate",)),
    (("study", "K", "--out", "{tmp}/d", "--values", "a,b"), ("--values", "comma-separated numbers")),
    (("study", "K", "--out", "{tmp}/d", "--values", "nan", "--t-end", "1"), ("--values", "nan")),
    (("study", "K", "--out", "{tmp}/d", "--values", "-3", "--t-end", "1"), ("--values", "-3")),
    (("study", "K", "--out", "{tmp}/d", "--t-end", "nan"), ("simulation.t_end",)),
    (("replay", FIXTURE, "--start-offset", "nan"), ("--start-offset",)),
    (("replay", FIXTURE, "--start-offset", "-1"), ("--start-offset",)),
    (("replay", FIXTURE, "--wait-for-subscribers", "1", "--wait-timeout", "nan"), ("--wait-timeout",)),
    (("replay", FIXTURE, "--wait-for-subscribers", "-1"), ("--wait-for-subscribers",)),
    (("replay", FIXTURE, "--topics", "/gradient_typo"), ("/gradient_typo", "not in the bag")),
    (("monitor", "hz", "/theta", "--duration", "nan"), ("--duration",)),
    (("monitor", "hz", "/theta", "--duration", "-1"), ("--duration",)),
    (("monitor", "hz", "/theta", "--window", "0"), ("--window",)),
    (("monitor", "dashboard", "--refresh", "0"), ("--refresh",)),
    (("monitor", "dashboard", "--refresh", "nan"), ("--refresh",)),
    (("monitor", "echo", "/theta", "--count", "-1"), ("--count",)),
    (("monitor", "list", "--wait", "nan"), ("--wait",)),
    # missing files and files that are not what they should be
    (("plot", "{tmp}/no_such_bag"), ("does not exist",)),
    (("summarize", "{file}"), ("not a readable MCAP file",)),
    (("replay", "{tmp}/no_such_bag"), ("does not exist",)),
    (("identify", "{tmp}/no_such.csv", "--out", "{tmp}/m.yaml"), ("does not exist",)),
    (("params", "--config", "{tmp}/no_such.yaml"), ("cannot read configuration",)),
    (("params", "--config", "{tmp}"), ("cannot read configuration",)),
    (("params", "--config", "{file}"), ("ros__parameters",)),
    (("reproduce", "--config", "{tmp}/no_such.yaml"), ("cannot read configuration",)),
    (("reproduce", "--clmoesp", "{file}"), ("ros__parameters",)),
    # a namespace the bag's topics are not in
    (("summarize", FIXTURE, "--namespace", "/robot9"), ("/robot9/theta", "--namespace")),
    (("plot", FIXTURE, "--namespace", "/robot9", "--out", "{tmp}/p.png"), ("/robot9/theta",)),
])
def test_every_verb_refuses_bad_paths_and_values_in_one_line(args, words, tmp_path, a_file):
    args = [a.format(tmp=tmp_path, file=a_file) for a in args]
    _one_line_exit_2(_cli(*args, cwd=tmp_path), *words)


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


def _cli_on_a_full_disk(size_bytes, *args, cwd=None):
    """The verb with a file-size limit standing in for a full disk (CPython ignores SIGXFSZ: a
    write past it fails with EFBIG, as one on a full disk fails with ENOSPC)."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (size_bytes, resource.RLIM_INFINITY))

    return subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd, preexec_fn=limit)


@pytest.mark.parametrize("target", ["metadata.yaml", "bag_v0_1_0_0.mcap", "."])
def test_an_output_over_the_input_bag_is_refused_and_the_bag_stays(tmp_path, target):
    bag = tmp_path / "bag"
    shutil.copytree(FIXTURE, bag)
    before = {path.name: path.read_bytes() for path in bag.iterdir()}
    out = bag / target if target != "." else next(bag.glob("*.mcap"))
    _one_line_exit_2(_cli("summarize", str(bag if target != "." else out), "--json", str(out)), "would overwrite")
    _one_line_exit_2(_cli("plot", str(bag), "--out", str(out)), "would overwrite")
    assert {path.name: path.read_bytes() for path in bag.iterdir()} == before


def test_an_output_a_verb_wrote_into_the_bag_directory_may_be_written_again(tmp_path):
    bag = tmp_path / "bag"
    shutil.copytree(FIXTURE, bag)
    recording = {path.name: path.read_bytes() for path in bag.iterdir()}
    for _ in range(2):                       # the second run replaces its own summary, not the bag
        proc = _cli("summarize", str(bag), "--json", str(bag / "summary.json"))
        assert proc.returncode == 0, proc.stderr
    assert (bag / "summary.json").is_file()
    assert {name: (bag / name).read_bytes() for name in recording} == recording


def test_simulate_on_a_full_disk_keeps_its_summary_and_leaves_no_half_written_file(tmp_path):
    import json

    out = tmp_path / "out"
    proc = _cli_on_a_full_disk(300_000, "simulate", "--t-end", "100", "--out", str(out),
                               "--json", str(tmp_path / "s.json"))
    _one_line_exit_2(proc, "--out", code=1)          # the input was fine: the output failed (exit 1)
    printed = json.loads(proc.stdout)
    assert json.loads((tmp_path / "s.json").read_text()) == printed          # --json first: it fit
    assert not (out / "series.csv").exists() and not list(out.glob(".*partial*")), sorted(out.iterdir())


@pytest.mark.graph
def test_run_keeps_its_result_when_its_plot_cannot_be_written(tmp_path):
    import json

    proc = _cli_on_a_full_disk(40_000, "run", "--t-end", "2", "--out", str(tmp_path / "out"),
                               "--json", str(tmp_path / "r.json"), "--log-dir", str(tmp_path / "logs"))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr      # (progress lines before)
    assert proc.stderr.strip().splitlines()[-1].startswith("deadzone-es run: error: cannot write into --out")
    # (the limit also fails Fast DDS's shared-memory segments, which it reports on stdout first)
    printed = json.loads(proc.stdout[proc.stdout.find("\n{") + 1:] if not proc.stdout.startswith("{") else proc.stdout)
    assert printed["steps"] == 200 and json.loads((tmp_path / "r.json").read_text()) == printed
    assert not (tmp_path / "out" / "run.png").exists()


def test_a_reader_that_goes_away_ends_the_verb_quietly(tmp_path):
    """``deadzone-es params | head -1``: the pipe closes under the verb, which ends without a traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.cli", "params"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()
    said = proc.stderr.read()
    assert proc.wait(timeout=300) == 141 and "Traceback" not in said, said


def test_sigterm_during_monitor_list_is_one_line_and_exit_143(tmp_path):
    """Issue 21.6: SIGTERM while ``monitor list`` waits for the graph ended in a traceback."""
    import os
    import signal

    from tests.paths import wait_for

    proc = subprocess.Popen([sys.executable, "-m", "deadzone_es_ros.cli", "monitor", "list", "--wait", "120"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(tmp_path))

    def rclpy_loaded():                  # the verb runs (its signal handling is in place before it)
        try:
            with open(f"/proc/{proc.pid}/maps", encoding="ascii", errors="replace") as fh:
                return "_rclpy_pybind11" in fh.read()
        except OSError:
            return proc.poll() is not None
    wait_for(rclpy_loaded, timeout=120, what="monitor list running", poll=0.1)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, (proc.returncode, err)
    assert "Traceback" not in err and err.strip().splitlines() == ["deadzone-es monitor: terminated (SIGTERM)"], err
