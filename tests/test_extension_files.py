"""A new gradient estimator is one file and a new linear model two (issue 18, "Done when"):
done here for real on a copy of the package and its config/, with no other edit. The
estimator (a finite difference across the dither's half-periods) declares its own parameter
and its bench preset; the model (the physical model on another wheel radius) its parameter,
its parameter files and the linear flag. Both then reach ``params``, ``simulate``, ``study``
and ``bench es``, and the model the Kalman-input study's model list."""

import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from tests.paths import ROOT

ESTIMATOR = textwrap.dedent('''\
    """extremum_seeker.estimator: fd -- a two-point finite difference of J across the halves of
    each dither period (split by the sign of d2, eq 3.9): xi = (J+ - J-) / (4a/pi)."""
    import numpy as np

    from ..estimators import register_estimator
    from ..parameter_spec import ParameterSpec, register_parameters


    class FiniteDifference:
        def __init__(self, config, batch, dither):
            self.period, self.phase, self.dither = config.period, config.phase, dither
            self.periods = int(config.parameters["fd_periods"])
            self.sums, self.counts, self.held, self.seen = np.zeros((2, batch)), np.zeros(2), np.zeros(batch), 0

        def estimate(self, k, cost, delta, active):
            if not active:
                return np.zeros_like(self.held)
            half = 0 if np.cos(2.0 * np.pi * (k - self.phase) / self.period) >= 0.0 else 1
            self.sums[half] += cost
            self.counts[half] += 1
            if (k + 1) % self.period == 0:
                self.seen += 1
                if self.seen >= self.periods and self.counts.min() > 0:
                    means = self.sums / self.counts[:, None]
                    self.held = (means[0] - means[1]) * np.pi / (4.0 * np.asarray(self.dither.amplitude))
                    self.sums[:], self.counts[:], self.seen = 0.0, 0.0, 0
            return self.held.copy()

        def activate(self):
            self.reset()

        def reset(self):
            self.sums[:], self.counts[:], self.held[:], self.seen = 0.0, 0.0, 0.0, 0


    register_parameters(ParameterSpec("extremum_seeker.fd_periods", "integer", 1,
                                      "fd: dither periods per finite difference", 1, 1000,
                                      nodes=("extremum_seeker",)))
    register_estimator("fd", FiniteDifference, bench_preset=((), {
        "extremum_seeker.period": 600, "extremum_seeker.amplitude": 0.15, "extremum_seeker.phase": 100,
        "extremum_seeker.gain": 0.01}))
    ''')
MODEL = textwrap.dedent('''\
    """plant.model: big_wheel -- the physical model (eqs A.10-A.11) on a wheel of radius big_wheel.r_t."""
    from ..models import WheelModel, physical_model, register_model
    from ..parameter_spec import ParameterSpec, register_parameters


    def big_wheel(params):
        model = physical_model({**params, "physical.r_t": params["big_wheel.r_t"]})
        return WheelModel("big_wheel", model.system, model.theta_state, model.output_names, model.initial_state)


    register_parameters(ParameterSpec("big_wheel.r_t", "double", 0.03, "big_wheel: wheel radius [m]",
                                      0.0, float("inf"), True, nodes=("plant", "controller")))
    register_model("big_wheel", big_wheel, "physical model on another wheel radius",
                   files=("physical.yaml", "big_wheel.yaml"), linear=True)
    ''')
OVERLAY = "/**:\n  ros__parameters:\n    plant:\n      model: big_wheel\n    big_wheel:\n      r_t: 0.03\n"


@pytest.fixture
def package(tmp_path):
    """A copy of the package and its config/ to extend (the repository is left alone)."""
    shutil.copytree(os.path.join(ROOT, "deadzone_es_ros"), tmp_path / "deadzone_es_ros",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(os.path.join(ROOT, "config"), tmp_path / "config")
    return tmp_path


def _run(package, *args):
    env = {**os.environ, "PYTHONPATH": str(package), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", *args], capture_output=True, text=True,
                          env=env, cwd=package, timeout=900)


def test_a_new_estimator_is_one_file_and_reaches_params_simulate_study_and_bench_es(package):
    (package / "deadzone_es_ros" / "core" / "extensions" / "fd.py").write_text(ESTIMATOR)   # the one file
    shown = _run(package, "params", "--set", "extremum_seeker.fd_periods:=2")
    assert shown.returncode == 0, shown.stderr
    assert "fd_periods: 2" in shown.stdout
    bad = _run(package, "simulate", "--t-end", "5", "--set", "extremum_seeker.fd_periods:=0")
    assert bad.returncode == 2 and "fd_periods" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    out = package / "sim"
    done = _run(package, "simulate", "--t-end", "60", "--es-start", "10", "--delta-hat0", "0",
                "--set", "extremum_seeker.estimator:=fd", "--set", "extremum_seeker.period:=600",
                "--set", "extremum_seeker.amplitude:=0.15", "--set", "extremum_seeker.phase:=100",
                "--set", "extremum_seeker.gain:=0.01", "--out", str(out))
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["delta_hat_final"] > 0.3                          # it moved δ̂ up from 0, toward δ = 2
    bench = _run(package, "bench", "es", "--estimators", "fd", "--models", "physical", "--starts", "0",
                 "--es-time", "20", "--json", str(package / "es.json"))
    assert bench.returncode == 0, bench.stderr
    row = json.loads((package / "es.json").read_text())["rows"][0]
    assert (row["estimator"], row["model"]) == ("fd", "physical") and row["final_delta_hat"][0] > 0.1
    study = _run(package, "study", "K", "--estimator", "fd", "--model", "physical", "--values", "0.01,0.03",
                 "--t-end", "260", "--out", str(package / "study"))            # ES from 200 s (physical.yaml)
    assert study.returncode == 0, study.stderr
    rows = json.loads((package / "study" / "study.json").read_text())["rows"]
    assert rows[0]["final_delta_hat"] > 0.0 and rows[1]["final_delta_hat"] > rows[0]["final_delta_hat"]


def test_a_new_linear_model_is_two_files_and_reaches_every_model_list(package):
    (package / "deadzone_es_ros" / "core" / "extensions" / "big_wheel.py").write_text(MODEL)   # file 1
    (package / "config" / "big_wheel.yaml").write_text(OVERLAY)                                 # file 2
    out = package / "sim"
    done = _run(package, "simulate", "--model", "big_wheel", "--t-end", "5", "--out", str(out))
    assert done.returncode == 0, done.stderr
    bench = _run(package, "bench", "es", "--estimators", "mopp", "--starts", "0", "--es-time", "5",
                 "--json", str(package / "es.json"))
    assert bench.returncode == 0, bench.stderr
    assert [r["model"] for r in json.loads((package / "es.json").read_text())["rows"]] == \
        ["physical", "clmoesp", "big_wheel"]                           # the default --models list
    study = _run(package, "study", "K", "--model", "big_wheel", "--values", "3", "--t-end", "10",
                 "--out", str(package / "study"))
    assert study.returncode == 0, study.stderr
    env = {**os.environ, "PYTHONPATH": str(package)}
    listed = subprocess.run([sys.executable, "-c", (
        "from deadzone_es_ros.benchmarks.kalman_input import MODEL_FILES\n"
        "from deadzone_es_ros.core.config import build_config\n"
        "from deadzone_es_ros.core.loop import plant_model\n"
        "print(MODEL_FILES['big_wheel'])\n"
        "a = plant_model(build_config({'plant.model': 'big_wheel'})).system.B\n"
        "b = plant_model(build_config({'plant.model': 'physical'})).system.B\n"
        "print(bool((a != b).any()))\n")], capture_output=True, text=True, env=env, cwd=package, timeout=300)
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.split("\n")[:2] == ["('physical.yaml', 'big_wheel.yaml')", "True"]
