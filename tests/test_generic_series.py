"""A new seeker series topic is one row of the topology table plus the line that computes it
(issue 18, item 6): done here for real on a copy of the package, the offline simulator,
series.csv and the plots carry it with no other edit; the compiled kernels, which do not
compute it, refuse it by name (the simulator then runs the step objects); a row without the
line that computes it is refused by name, never a silent column of zeros."""

import csv
import os
import shutil
import subprocess
import sys

import pytest

from tests.paths import ROOT

ROW = '''    Topic("/dither", "std_msgs/msg/Float64", "extremum_seeker", (), "dither d1(k+1) = delta - delta_hat",
          series="dither", label="d1", panel=True),
)

BY_NAME'''
FIELD = ("    gradient: np.ndarray     # ξ(k)\n",
         "    gradient: np.ndarray     # ξ(k)\n    dither: np.ndarray       # d1(k+1) = δ(k+1) − δ̂(k+1)\n")
LINE = ("        return SeekerOutput(self.delta, self.delta_hat.copy(), cost, gradient)",
        "        return SeekerOutput(self.delta, self.delta_hat.copy(), cost, gradient, self.delta - self.delta_hat)")


def _edit(path, old, new):
    text = open(path, encoding="utf-8").read()
    assert text.count(old) == 1, f"{path}: the edit's anchor moved"
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text.replace(old, new))


@pytest.fixture
def package(tmp_path):
    """A copy of the package to edit (the repository is left alone)."""
    shutil.copytree(os.path.join(ROOT, "deadzone_es_ros"), tmp_path / "deadzone_es_ros",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _run(package, *args):
    env = {**os.environ, "PYTHONPATH": str(package), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=package,
                          timeout=600)


def test_a_new_seeker_series_is_one_row_and_one_computed_field(package):
    core = package / "deadzone_es_ros" / "core"
    _edit(core / "topology.py", ")\n\nBY_NAME", ROW)                      # file 1: the row
    _edit(core / "extremum_seeker.py", *FIELD)                           # file 2: the field ...
    _edit(core / "extremum_seeker.py", *LINE)                            # ... and the line computing it
    out = package / "out"
    done = _run(package, "-m", "deadzone_es_ros.cli", "simulate", "--t-end", "30", "--es-start", "1",
                "--out", str(out))
    assert done.returncode == 0, done.stderr
    with open(out / "series.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert "dither" in rows[0]
    # d1(k+1) = δ(k+1) − δ̂(k+1) (series.csv's delta is δ(k), its delta_hat δ̂(k+1)), bit for bit
    assert all(float(rows[k]["dither"]) == float(rows[k + 1]["delta"]) - float(rows[k]["delta_hat"])
               for k in range(len(rows) - 1))
    assert any(float(r["dither"]) != 0.0 for r in rows)                   # computed, not a column of zeros
    assert (out / "run.png").stat().st_size > 0
    # the compiled kernels do not compute it: named, and "compiled" refuses it in one line
    check = _run(package, "-c", (
        "from deadzone_es_ros.core.config import build_config\n"
        "from deadzone_es_ros.core.simulation import simulate\n"
        "from deadzone_es_ros.core.errors import ConfigError\n"
        "config = build_config({'simulation.t_end': 5.0})\n"
        "print(simulate(config).extra)\n"
        "try:\n    simulate(config, path='compiled')\nexcept ConfigError as exc:\n    print('refused:', exc)\n"))
    assert check.returncode == 0, check.stderr
    assert "'path': 'objects'" in check.stdout and "series dither" in check.stdout
    assert "refused: the compiled simulator cannot run this configuration: series dither" in check.stdout


def test_a_series_row_without_the_line_that_computes_it_is_refused_by_name(package):
    _edit(package / "deadzone_es_ros" / "core" / "topology.py", ")\n\nBY_NAME", ROW)
    done = _run(package, "-m", "deadzone_es_ros.cli", "simulate", "--t-end", "1")
    assert done.returncode != 0
    assert "topic /dither of extremum_seeker has series 'dither', which ExtremumSeeker.step does not compute" \
        in done.stderr
