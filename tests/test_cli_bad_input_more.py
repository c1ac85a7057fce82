"""More bad input (review findings): one line naming the problem, exit status 2 (1 for an output
that could not be written after the work: a full disk), no traceback, no lost result — study and identify outputs, identify's CSV input, malformed bag records."""

import json
import os
import resource
import shutil
import subprocess
import sys

import numpy as np
import pytest

from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.io.bag import GRAPH_TOPICS, BagWriter, run_metadata_for
from deadzone_es_ros.io.parameter_files import load_config

from tests.cli import cli
from .paths import PHYSICAL, ROOT
from .test_bag import float64, joint_state, write_synthetic_bag

FIXTURE = f"{ROOT}/tests/fixtures/bag_v0_1_0"
IDENTIFY = os.path.join(ROOT, "config", "identify.yaml")
TS_NS = 10_000_000


def _cli(*args, cwd=None, fsize=None):
    """The verb in this process (tests/cli.py); with ``fsize`` (a file-size limit standing in for
    a full disk) in a process of its own, whose limit cannot reach the test runner."""
    if not fsize:
        return cli(*map(str, args), cwd=cwd or ROOT)
    # numba's cache of the kernels, written here without the limit: the process under it only
    # loads it (on a fresh clone its first compile wrote the cache into the limit: 'File too large'
    # before the output the test is about)
    from deadzone_es_ros.core import kernels

    kernels.warm_up()

    def limit():                                     # a full disk: writes past fsize bytes fail (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=cwd or ROOT, preexec_fn=limit)


def _one_line(proc, code, *words):
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    for word in words:
        assert word in proc.stderr, proc.stderr


# -- study ---------------------------------------------------------------------------------------------

def test_study_prints_its_table_before_an_output_write_fails(tmp_path):
    proc = _cli("study", "K", "--t-end", "5", "--out", tmp_path / "d", fsize=5000)
    _one_line(proc, 1, "cannot write", "study.png", "File too large")
    lines = proc.stdout.splitlines()          # the table (header, rule, 5 rows), then: ES never started in 5 s
    assert proc.stdout.startswith("| K | final δ̂") and len(lines) == 2 + 5 + 1, proc.stdout
    assert lines[-1].startswith("note: extremum seeking starts at 200"), proc.stdout


@pytest.mark.parametrize("param, values, words", [
    ("K", "1e308", ("--values", "1e+308", "extremum_seeker.gain", "<= 1e+06")),
    ("a", "3,1000", ("--values", "1000", "extremum_seeker.amplitude")),
    ("phase", "1e30", ("--values", "1e+30", "extremum_seeker.phase")),
])
def test_study_values_outside_the_parameters_range_are_refused_like_a_single_value(tmp_path, param, values, words):
    _one_line(_cli("study", param, "--values", values, "--t-end", "1", "--out", tmp_path / "d"), 2, *words)
    assert not (tmp_path / "d" / "study.json").exists()


def test_study_with_every_value_refused_is_an_error(tmp_path):
    # L = 1 × N is in the period's range but refused by the run (L must exceed N)
    proc = _cli("study", "L", "--values", "1", "--t-end", "1", "--out", tmp_path / "d")
    _one_line(proc, 2, "every value of L was refused", "must exceed the cost window")


# -- identify: outputs -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def identification_csv(tmp_path_factory):
    """An offline identification run's identification.csv (physical model, PRBS, 30 s)."""
    out = tmp_path_factory.mktemp("idrun")
    proc = _cli("simulate", "--config", PHYSICAL, "--config", IDENTIFY, "--t-end", "30", "--out", out)
    assert proc.returncode == 0, proc.stderr
    return out / "identification.csv"


def test_identify_refuses_an_unknown_plot_format_before_any_work(tmp_path, identification_csv):
    proc = _cli("identify", identification_csv, "--out", tmp_path / "m.yaml", "--plot", tmp_path / "m.xyz",
                "--json", tmp_path / "m.json")
    _one_line(proc, 2, "--plot", "m.xyz", "format 'xyz' is not supported", ".png")
    assert not (tmp_path / "m.yaml").exists() and not (tmp_path / "m.json").exists() and not proc.stdout


def test_identify_writes_its_json_before_a_plot_write_fails(tmp_path, identification_csv):
    proc = _cli("identify", identification_csv, "--out", tmp_path / "m.yaml", "--plot", tmp_path / "m.png",
                "--json", tmp_path / "m.json", fsize=20000)
    _one_line(proc, 1, "cannot write --plot", "File too large")
    assert "VAF on the held-out part" in proc.stdout
    assert json.loads((tmp_path / "m.json").read_text())["order"] == 4
    assert "design_model: identified" in (tmp_path / "m.yaml").read_text()


# -- identify: CSV input ---------------------------------------------------------------------------------

@pytest.mark.parametrize("damage, words", [
    (lambda lines: lines[:3] + [lines[3].rsplit(",", 1)[0]] + lines[4:], ("line 4", "4 columns", "has 5")),
    (lambda lines: lines[:1], ("header but no data",)),
    (lambda lines: [lines[0]] + ["1.5," + line.split(",", 1)[1] for line in lines[1:]], ("column t",)),
    (lambda lines: lines[:2] + ["0.01,x,0,0,0"] + lines[3:], ("line 3", "not a row of numbers")),
], ids=["row_of_another_width", "header_only", "constant_t", "not_a_number"])
def test_identify_names_the_file_and_the_problem_of_a_malformed_csv(tmp_path, identification_csv, damage, words):
    lines = identification_csv.read_text().splitlines()
    bad = tmp_path / "identification.csv"
    bad.write_text("\n".join(damage(lines)) + "\n")
    proc = _cli("identify", bad, "--out", tmp_path / "m.yaml")
    _one_line(proc, 2, str(bad), *words)
    assert not (tmp_path / "m.yaml").exists()


def test_identify_calls_a_csv_that_is_not_utf8_what_it_is(tmp_path):
    bad = tmp_path / "identification.csv"
    bad.write_bytes(b"t,excitation,u_applied,y1\n0,\xff\xfe,0,0\n")
    _one_line(_cli("identify", bad, "--out", tmp_path / "m.yaml"), 2, str(bad), "not a UTF-8 text file")


# -- identify: a truncated bag ------------------------------------------------------------------------------

def test_identify_warns_about_a_truncated_bag_and_exits_1_like_summarize(tmp_path):
    config = load_config([PHYSICAL, IDENTIFY], **{"simulation.t_end": 30.0})
    result = simulate(config)
    bag = tmp_path / "cut"
    writer = BagWriter(bag, chunk_size=4096)
    writer.set_run_metadata(run_metadata_for(dict(config.parameters), "lockstep"))
    for topic in ("/excitation", "/measurement"):
        writer.add_topic(topic, GRAPH_TOPICS[topic])
    y = np.asarray(result["y"]).reshape(result.steps, -1)
    for k in range(result.steps):
        writer.write("/excitation", float64(result["excitation"][k]), k * TS_NS)
        writer.write("/measurement", joint_state(k * TS_NS, [*y[k], result["u_applied"][k]]), k * TS_NS)
    writer.close()
    mcap_file = bag / "cut_0.mcap"
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:int(len(data) * 0.7)])
    proc = _cli("identify", bag, "--out", tmp_path / "m.yaml", "--block-rows", "10")
    _one_line(proc, 1, "deadzone-es identify: warning:", "truncated after", "readable")
    assert "VAF on the held-out part" in proc.stdout and (tmp_path / "m.yaml").is_file()


# -- malformed bag metadata and records -------------------------------------------------------------------

@pytest.mark.parametrize("files", ["5", "[null]", "[7]"])
def test_a_metadata_yaml_with_malformed_file_paths_is_read_past_with_a_warning(tmp_path, files):
    bag = tmp_path / "bag"
    shutil.copytree(FIXTURE, bag)
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    start = text.index("  relative_file_paths:")
    end = text.index("\n  ", text.index("\n", start) + 1)           # the key and its one list entry
    meta.write_text(text[:start] + f"  relative_file_paths: {files}" + text[end:])
    proc = _cli("summarize", bag)
    _one_line(proc, 0, "warning: metadata.yaml is unreadable", "relative_file_paths")
    assert '"steps": 300' in proc.stdout
    (bag / "bag_v0_1_0_0.mcap").rename(bag / "other.mcap")
    shutil.copy(bag / "other.mcap", bag / "second.mcap")           # no single .mcap to fall back to
    _one_line(_cli("plot", bag, "--out", tmp_path / "p.png"), 2, str(bag), "relative_file_paths")


@pytest.mark.parametrize("field, value, words", [
    ("parameters", "not a map", ("'parameters' must be a map", "str")),
    ("parameters", [1, 2], ("'parameters' must be a map", "list")),
    ("namespace", 5, ("'namespace' must be a ROS namespace", "int 5")),
])
@pytest.mark.parametrize("verb", ["summarize", "plot", "identify"])
def test_a_run_record_field_of_the_wrong_type_names_the_bag_and_the_field(tmp_path, field, value, words, verb):
    bag = tmp_path / "bag"
    run = run_metadata_for({}, "lockstep")
    run[field] = value
    write_synthetic_bag(bag, steps=5, run=run)
    args = {"summarize": (), "plot": ("--out", tmp_path / "p.png"), "identify": ("--out", tmp_path / "m.yaml")}
    _one_line(_cli(verb, bag, *args[verb]), 2, str(bag), *words)


def _bag_with_a_short_float64(path, topic):
    writer = BagWriter(path)
    writer.set_run_metadata(run_metadata_for({}, "lockstep"))
    for name in ("/theta", "/delta_hat", "/cost", "/gradient", "/excitation", "/measurement"):
        writer.add_topic(name, GRAPH_TOPICS[name])
    for k in range(5):
        for name in ("/theta", "/delta_hat", "/cost", "/gradient", "/excitation"):
            data = b"\x00\x01\x00\x00\x00\x00" if (name == topic and k == 2) else float64(0.1 * k)
            writer.write(name, data, k * TS_NS)
        writer.write("/measurement", joint_state(k * TS_NS, [0.0, 0.0, 0.0]), k * TS_NS)
    writer.close()


@pytest.mark.parametrize("verb, topic", [("summarize", "/theta"), ("plot", "/cost"), ("identify", "/excitation")])
def test_a_float64_message_of_six_bytes_names_the_bag_and_the_topic(tmp_path, verb, topic):
    bag = tmp_path / "bag"
    _bag_with_a_short_float64(bag, topic)
    args = {"summarize": (), "plot": ("--out", tmp_path / "p.png"), "identify": ("--out", tmp_path / "m.yaml")}
    _one_line(_cli(verb, bag, *args[verb]), 2, str(bag), topic, "6 bytes")
