"""Closed-loop identification (issue #9): excitation in the loop, CL-MOESP / PO-MOESP (Appendix B),
the ``identify`` verb, the ``identified`` design model, and a cross-check against nfoursid."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from deadzone_es_ros.cli import main as cli_main
from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.excitation import build_excitation
from deadzone_es_ros.core.identification import (IdentificationError, cl_moesp, frequency_response,
                                                 match_eigenvalues, po_moesp, simulate_model)
from deadzone_es_ros.core.loop import build_controller, build_design, plant_model
from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.io.parameter_files import load_config

from .paths import ROOT, ros_domain

CONFIG = os.path.join(ROOT, "config")
IDENTIFY = {"extremum_seeker.start_time": -1.0, "excitation.kind": "prbs", "excitation.amplitude": 3.0,
            "excitation.seed": 1}


def _identification_run(t_end: float, **params):
    config = build_config({**IDENTIFY, "simulation.t_end": t_end, **params})
    result = simulate(config)
    assert result.stopped_reason is None
    return config, result


def _eig_error(model, true_A) -> np.ndarray:
    paired, true = match_eigenvalues(model.eigenvalues, np.linalg.eigvals(true_A))
    return np.abs(paired - true) / np.abs(true)


# -- excitation ---------------------------------------------------------------------------------------

def test_excitation_none_adds_nothing_and_leaves_the_run_bit_identical():
    base = build_config({"simulation.t_end": 20.0})
    assert build_controller(base).excitation is None
    # every other excitation parameter set, kind none: the same numbers bit for bit
    other = base.with_overrides(**{"excitation.amplitude": 5.0, "excitation.seed": 7,
                                   "excitation.clock_period": 3})
    a, b = simulate(base), simulate(other)
    for name in ("theta", "u", "u_applied", "delta_hat", "cost", "gradient"):
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.any(a["excitation"])


def test_excitation_is_deterministic_random_access_and_windowed():
    params = build_config({"excitation.kind": "prbs", "excitation.amplitude": 2.0, "excitation.clock_period": 4,
                           "excitation.start_time": 1.0, "excitation.stop_time": 50.0}).parameters
    exc = build_excitation(params)
    seq = exc.sequence(6000)
    assert not np.any(seq[:100]) and not np.any(seq[5000:])
    assert set(np.unique(seq[100:5000])) == {-2.0, 2.0}
    assert np.all(seq[100:5000].reshape(-1, 4) == seq[100:5000:4, None])       # held for 4 samples
    fresh = build_excitation(params)
    assert [fresh.value(k) for k in (4999, 100, 4500)] == [seq[4999], seq[100], seq[4500]]
    ms = build_excitation(build_config({"excitation.kind": "multisine", "excitation.amplitude": 0.5}).parameters)
    assert np.std(ms.sequence(20000)) == pytest.approx(0.5, rel=0.1)


# -- CL-MOESP on the physical model -----------------------------------------------------------------

def test_noise_free_physical_model_eigenvalues_and_frequency_response():
    config, result = _identification_run(100.0, true_dead_zone=0.0)
    true = plant_model(config)
    model = cl_moesp(result["excitation"], result["u_applied"], result["y"], order=4, block_rows=10)
    assert np.max(_eig_error(model, true.A)) < 0.01
    assert model.singular_values[4] < 1e-6 * model.singular_values[3]      # order 4 is visible
    f = np.logspace(-1, 1, 60)
    G = frequency_response(model.A, model.B, model.C, model.D, f, config.sample_time)
    Gt = frequency_response(true.A, true.B.reshape(-1, 1), true.C, true.D.reshape(-1, 1), f, config.sample_time)
    db = 20 * np.log10(np.abs(G) / np.abs(Gt))
    assert np.max(np.abs(db)) < 1.0


@pytest.fixture(scope="module")
def noisy_identification(tmp_path_factory):
    """δ = 2, sensor noise 1e-3: identification run, CL-MOESP, and the overlay written by the verb."""
    out = tmp_path_factory.mktemp("ident")
    noise = out / "noise.yaml"
    noise.write_text("/**:\n  ros__parameters:\n    measurement_noise_std: 1.0e-3\n")
    run_dir = out / "run"
    files = ["--config", os.path.join(CONFIG, "physical.yaml"), "--config", os.path.join(CONFIG, "identify.yaml"),
             "--config", str(noise)]
    assert cli_main(["simulate", *files, "--out", str(run_dir)]) == 0
    overlay = out / "model.yaml"
    assert cli_main(["identify", str(run_dir), "--out", str(overlay), "--plot", str(out / "id.png"),
                     "--json", str(out / "id.json"), "--config", os.path.join(CONFIG, "physical.yaml")]) == 0
    return out, noise, overlay


def test_noisy_dead_zone_data_identified_within_5_percent(noisy_identification):
    import json

    out, _, _ = noisy_identification
    summary = json.loads((out / "id.json").read_text())
    assert max(summary["eigenvalue_relative_error"]) < 0.05
    assert min(summary["vaf_percent"]) > 90.0
    assert (out / "id.png").read_bytes()[:4] == b"\x89PNG"


def test_lqg_on_identified_model_stabilises_physical_plant_and_es_finds_delta(noisy_identification):
    _, noise, overlay = noisy_identification
    files = [os.path.join(CONFIG, "physical.yaml"), str(noise), str(overlay)]
    config = load_config(files, **{"simulation.t_end": 1000.0})
    assert config.controller.design_model == "identified" and config.plant.model == "physical"
    # closed loop of the true plant with the identified LQG (predictive filter, fed u_applied)
    design, true = build_design(config), plant_model(config)
    A, B, C = true.A, true.B.reshape(-1, 1), true.C
    Ah, Bh, Ch, Dh, K, L = design.A, design.B.reshape(-1, 1), design.C, design.D.reshape(-1, 1), design.K, design.L
    u_x = np.zeros((1, A.shape[0]))
    u_xh = -K.reshape(1, -1)
    closed = np.block([[A + B @ u_x, B @ u_xh],
                       [L @ C, Ah + Bh @ u_xh - L @ Ch - L @ Dh @ u_xh]])
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0
    result = simulate(config)
    assert result.stopped_reason is None
    assert result["delta_hat"][-1] == pytest.approx(2.0, abs=0.1)


def test_printed_clmoesp_model_as_plant_recovers_its_unstable_pole():
    config, result = _identification_run(100.0, **{"plant.model": "clmoesp", "tilt_limit": 10.0,
                                                   "true_dead_zone": 2.0, "measurement_noise_std": 1.0e-3})
    true_A = plant_model(config).A
    model = cl_moesp(result["excitation"], result["u_applied"], result["y"], order=5, block_rows=20)
    assert np.max(_eig_error(model, true_A)) < 0.01
    unstable = model.eigenvalues[np.argmax(np.abs(model.eigenvalues))]
    assert unstable.real == pytest.approx(1.0808, rel=0.01) and abs(unstable.imag) < 1e-9


def test_open_loop_moesp_is_biased_in_closed_loop_and_cl_moesp_is_not():
    # Large sensor noise, small excitation: the feedback correlates U_f with the future noise.
    config, result = _identification_run(300.0, true_dead_zone=0.0, measurement_noise_std=5.0e-2,
                                         **{"excitation.amplitude": 0.3})
    true_A = plant_model(config).A
    r, u, y = result["excitation"], result["u_applied"], result["y"]
    cl = _eig_error(cl_moesp(r, u, y, 4, 10), true_A)
    po = _eig_error(po_moesp(u, y, 4, 10), true_A)
    assert np.max(cl) < 0.01
    assert np.max(po) > 0.05 and np.max(po) > 10 * np.max(cl)


# -- errors ---------------------------------------------------------------------------------------------

def test_bad_data_raises_identification_errors():
    rng = np.random.default_rng(0)
    r = rng.choice([-1.0, 1.0], 400)
    y = np.column_stack([np.cumsum(r) * 0.01, r])
    with pytest.raises(IdentificationError, match="excitation"):
        cl_moesp(np.zeros(400), r, y, 2, 5)
    with pytest.raises(IdentificationError, match="too short"):
        cl_moesp(r[:50], r[:50], y[:50], 2, 20)
    with pytest.raises(IdentificationError, match="rank"):
        cl_moesp(r, r, y, 6, 5)


def test_identify_verb_refuses_bad_input_with_one_line_and_exit_2(tmp_path, capsys):
    from .test_bag import write_synthetic_bag

    bag = tmp_path / "bag"
    write_synthetic_bag(bag, steps=20)
    assert cli_main(["identify", str(bag), "--out", str(tmp_path / "m.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/excitation" in err[0]
    run = tmp_path / "run"
    assert cli_main(["simulate", "--config", os.path.join(CONFIG, "identify.yaml"), "--t-end", "0.5",
                     "--out", str(run)]) == 0
    capsys.readouterr()
    assert cli_main(["identify", str(run), "--out", str(tmp_path / "m.yaml"), "--block-rows", "40"]) == 2
    assert "too short" in capsys.readouterr().err
    run = tmp_path / "run2"
    assert cli_main(["simulate", "--config", os.path.join(CONFIG, "identify.yaml"), "--t-end", "20",
                     "--out", str(run)]) == 0
    capsys.readouterr()
    assert cli_main(["identify", str(run), "--out", str(tmp_path / "m.yaml"), "--order", "6"]) == 2
    assert "rank" in capsys.readouterr().err


# -- cross-check against a maintained implementation (nfoursid) -------------------------------------------

def test_po_moesp_and_nfoursid_recover_the_same_eigenvalues_on_open_loop_data():
    import pandas as pd
    from nfoursid.nfoursid import NFourSID

    rng = np.random.default_rng(4)
    poles = np.array([0.95, 0.8, 0.5 + 0.3j, 0.5 - 0.3j])
    A = np.array([[0.95, 0, 0, 0], [0.1, 0.8, 0, 0], [0, 0.2, 0.5, 0.3], [0, 0, -0.3, 0.5]])
    B = np.array([[1.0], [0.5], [-0.3], [0.2]])
    C = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, -1.0]])
    D = np.zeros((2, 1))
    u = rng.normal(size=(2000, 1))
    y = simulate_model(A, B, C, D, u) + 1e-3 * rng.normal(size=(2000, 2))
    ours = po_moesp(u, y, 4, 10).eigenvalues
    frame = pd.DataFrame({"u": u[:, 0], "y1": y[:, 0], "y2": y[:, 1]})
    library = NFourSID(frame, output_columns=["y1", "y2"], input_columns=["u"], num_block_rows=10)
    library.subspace_identification()
    state_space, _ = library.system_identification(rank=4)
    theirs = np.linalg.eigvals(state_space.a)
    paired, ref = match_eigenvalues(ours, theirs)
    assert np.max(np.abs(paired - ref)) < 2e-3
    paired_true, true = match_eigenvalues(ours, poles)
    assert np.max(np.abs(paired_true - true)) < 2e-3


# -- the graph: record an identification experiment, identify from the bag --------------------------------

@pytest.mark.graph
def test_identification_from_a_recorded_graph_bag(tmp_path):
    bag = tmp_path / "bag"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(ros_domain(59)))
    run = subprocess.run([sys.executable, "-m", "deadzone_es_ros.cli", "run",
                          "--config", os.path.join(CONFIG, "physical.yaml"),
                          "--config", os.path.join(CONFIG, "identify.yaml"),
                          "--t-end", "30", "--record", str(bag), "--json", str(tmp_path / "run.json")],
                         env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    overlay = tmp_path / "model.yaml"
    assert cli_main(["identify", str(bag), "--out", str(overlay), "--block-rows", "10",
                     "--json", str(tmp_path / "id.json")]) == 0
    import json

    summary = json.loads((tmp_path / "id.json").read_text())
    assert summary["true_model"] == "physical"
    assert max(summary["eigenvalue_relative_error"]) < 0.01
    # the overlay is a parameter file the nodes accept
    config = load_config([os.path.join(CONFIG, "physical.yaml"), str(overlay)])
    assert config.controller.design_model == "identified"
