"""The two WHEEL models against the matrices printed in the thesis."""

import numpy as np
import pytest

from deadzone_es_ros.core.loop import plant_model
from deadzone_es_ros.core.models import physical_continuous
from deadzone_es_ros.io.parameter_files import load_config

from .paths import CLMOESP, PHYSICAL


@pytest.fixture(scope="module")
def params():
    return load_config([PHYSICAL]).parameters


def test_physical_continuous_model_reproduces_printed_Ac_and_Bc(params):
    table = {k.split(".", 1)[1]: v for k, v in params.items()
             if k.startswith("physical.") and k not in ("physical.theta_state", "physical.initial_state")}
    sys = physical_continuous(table)
    printed_A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [104.05, 0, 0, 0.06], [-341.64, 0, 0, -0.37]])
    printed_B = np.array([0, 0, 37.8, -232.7])
    # Printed to two decimals (4.8); g is not in Table 4.1, so allow 0.1 %.
    np.testing.assert_allclose(sys.A, printed_A, rtol=1e-3, atol=6e-3)
    np.testing.assert_allclose(np.ravel(sys.B), printed_B, rtol=2e-3)


def test_physical_discrete_model_reproduces_printed_zoh_matrices(params):
    model = plant_model(load_config([], **params))
    printed_A = np.array([[1, 0, 0.01, 0], [-0.02, 1, -0.0001, 0.01], [1.04, 0, 1, 0], [-3.42, 0, -0.02, 1]])
    printed_B = np.array([0.002, -0.01, 0.38, -2.32])
    np.testing.assert_allclose(model.A, printed_A, atol=6e-3)
    # printed to two decimals: half a unit of the last digit
    np.testing.assert_allclose(model.B, printed_B, atol=5e-3)
    np.testing.assert_array_equal(model.C, [[0, 1, 0, 0], [0, 0, 1, 0]])
    assert model.system.dt == 0.01
    assert model.theta_state == 0 and model.initial_state == (0.01, 0.0, 0.0, 0.0)


def test_physical_model_is_open_loop_unstable(params):
    assert np.max(np.abs(np.linalg.eigvals(plant_model(load_config([], **params)).A))) > 1.0


def test_clmoesp_model_is_the_printed_five_state_model_with_feedthrough():
    params = load_config([PHYSICAL, CLMOESP]).parameters
    model = plant_model(load_config([], **params))
    assert model.n_states == 5 and model.has_feedthrough
    assert model.A[0, 0] == 1.0033 and model.A[4, 4] == 0.9341
    np.testing.assert_array_equal(model.D, [-0.0108, 0.0401])
    # The unstable pole the README discusses (≈ 1.0808).
    assert np.max(np.abs(np.linalg.eigvals(model.A))) == pytest.approx(1.0808, abs=1e-4)


def test_the_physical_models_zoh_equals_python_controls_c2d_bit_for_bit():
    import control

    from deadzone_es_ros.core.models import build_model, physical_continuous
    from deadzone_es_ros.core.parameters import check_parameters

    params = check_parameters({})
    model = build_model(params, "physical")
    table = {k: params[f"physical.{k}"] for k in ("M", "m", "J_p", "J_t", "J_m", "l", "r_t", "c", "K_t",
                                                   "gear_ratio", "efficiency", "gravity")}
    reference = control.c2d(physical_continuous(table), params["sample_time"], method="zoh")
    for name in "ABCD":
        assert np.array_equal(np.asarray(getattr(model.system, name)), np.asarray(getattr(reference, name))), name


def test_building_the_plant_never_imports_python_control():
    """A restarted plant node must not pay python-control's second-long import (only the LQG
    design needs it)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from deadzone_es_ros.core.config import build_config\n"
            "from deadzone_es_ros.core.loop import build_plant, build_seeker\n"
            "for model in ('physical', 'clmoesp'):\n"
            "    config = build_config({'plant.model': model})\n"
            "    build_plant(config); build_seeker(config)\n"
            "print('control' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
