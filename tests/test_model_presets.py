"""A model comes with the parameters its experiment needs (core/models.py presets): `--model
clmoesp`, `--config config/clmoesp.yaml` alone, physical.yaml + clmoesp.yaml and
`-p plant.model:=clmoesp` on the nodes all give the CL-MOESP experiment; a parameter the user
sets explicitly wins over the preset."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.models import MODELS, model_presets
from deadzone_es_ros.core.parameters import SPECS
from deadzone_es_ros.io.parameter_files import load_config
from tests.cli import cli
from tests.paths import CLMOESP, PHYSICAL, ros_domain

#: 30 s with the ES on from 5 s: K = 1 and K = 3 give different δ̂ within the run, and the
#: clmoesp start-up transient (|x5| ≈ 1.18 at step 15) stops the plant at the 1 rad default.
SHORT = {"simulation.t_end": 30.0, "extremum_seeker.start_time": 5.0}


def test_clmoesp_presets_differ_from_the_table_defaults_and_are_valid():
    presets = model_presets("clmoesp")
    assert presets == {"tilt_limit": 10.0, "extremum_seeker.gain": 1.0, "extremum_seeker.edge_slope": 0.057}
    assert all(SPECS[name].default != value for name, value in presets.items())
    assert model_presets("physical") == {} and model_presets("no such model") == {} and model_presets(3) == {}
    assert MODELS["clmoesp"].presets == presets


def test_the_model_choice_alone_gives_the_presets_and_an_explicit_value_wins():
    config = build_config({"plant.model": "clmoesp"})
    assert (config.plant.tilt_limit, config.seeker.gain) == (10.0, 1.0)
    config = build_config({"plant.model": "clmoesp", "tilt_limit": 1.0, "extremum_seeker.gain": 3.0})
    assert (config.plant.tilt_limit, config.seeker.gain) == (1.0, 3.0)
    assert build_config({"model": "clmoesp"}).seeker.gain == 1.0            # the old name too
    physical = build_config({})
    assert (physical.plant.tilt_limit, physical.seeker.gain) == (1.0, 3.0)


def test_every_way_of_choosing_clmoesp_builds_the_same_experiment():
    ways = [load_config([CLMOESP]), load_config([PHYSICAL, CLMOESP]), load_config([], **{"plant.model": "clmoesp"}),
            load_config([PHYSICAL], **{"plant.model": "clmoesp"})]
    reference = dict(ways[1].parameters)
    for config in ways:
        assert dict(config.parameters) == reference
    # physical.yaml's t_end equals the default, so the files differ in nothing else
    assert reference["tilt_limit"] == 10.0 and reference["extremum_seeker.gain"] == 1.0


def _cli(*arguments):
    return cli(*arguments)


@pytest.mark.parametrize("choice", [["--model", "clmoesp"], ["--config", CLMOESP],
                                    ["--config", PHYSICAL, "--config", CLMOESP]],
                         ids=["model-flag", "clmoesp-yaml-alone", "physical-plus-clmoesp"])
def test_simulate_runs_the_clmoesp_experiment_whichever_way_it_is_chosen(choice, tmp_path):
    done = _cli("simulate", *choice, "--t-end", "30", "--es-start", "5", "--json", str(tmp_path / "s.json"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["stopped_reason"] is None and summary["steps"] == 3000 and summary["model"] == "clmoesp"
    from deadzone_es_ros.core.simulation import simulate

    expected = simulate(load_config([PHYSICAL, CLMOESP], **SHORT))
    assert summary["delta_hat_final"] == float(expected["delta_hat"][-1])
    thesis_gain = simulate(load_config([], **{**SHORT, "plant.model": "clmoesp", "extremum_seeker.gain": 3.0}))
    assert thesis_gain["delta_hat"][-1] != expected["delta_hat"][-1]      # the gain preset mattered


def test_without_the_presets_the_clmoesp_plant_stops_on_the_tilt_limit():
    """What `--model clmoesp` did before the presets: the 1 rad stop at step 15."""
    from deadzone_es_ros.core.simulation import simulate

    result = simulate(load_config([], **{**SHORT, "plant.model": "clmoesp", "tilt_limit": 1.0}))
    assert result.stopped_reason and "tilt limit" in result.stopped_reason and result.steps < 100


@pytest.mark.graph
@pytest.mark.parametrize("choice", [["--model", "clmoesp"], ["--config", CLMOESP]],
                         ids=["model-flag", "clmoesp-yaml-alone"])
def test_the_graph_runs_the_clmoesp_experiment_from_the_model_choice_alone(choice, tmp_path):
    """The nodes apply the presets too: the plant does not stop at 1 rad, the seeker runs K = 1
    (the lockstep graph equals simulate of physical.yaml + clmoesp.yaml)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain(71)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    done = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "run", *choice, "--t-end", "30",
                           "--es-start", "5", "--json", str(tmp_path / "run.json"), "--log-dir", str(tmp_path / "logs")],
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((tmp_path / "run.json").read_text())
    from deadzone_es_ros.core.simulation import simulate

    expected = simulate(load_config([PHYSICAL, CLMOESP], **SHORT))
    assert summary["stopped_reason"] is None and summary["steps"] == 3000
    assert summary["delta_hat_final"] == float(expected["delta_hat"][-1])
    assert np.isfinite(summary["cost_final"])
