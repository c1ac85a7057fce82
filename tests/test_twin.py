"""The nonlinear twin (plant.model: nonlinear, core/twin.py): A.1–A.2 by RK4 agrees with the
physical model's linearisation, with a reference integrator and with energy conservation; its
non-idealities do what they say, are seeded, and the object path equals the compiled path."""

import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.core.loop import build_plant
from deadzone_es_ros.core.models import build_model, physical_continuous_matrices, zero_order_hold
from deadzone_es_ros.core.simulation import simulate, simulate_batch
from deadzone_es_ros.core.twin import NonlinearWheelPlant, derivative, energy, table
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import PHYSICAL, ROOT

TWIN = os.path.join(ROOT, "config", "twin.yaml")


def twin_params(**overrides):
    return build_config({"plant.model": "nonlinear", **overrides}).parameters


def jacobian(params, h=1e-6):
    """Central differences of ẋ = f(x, u) at the upright equilibrium."""
    A = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, j] = (derivative(e, 0.0, params) - derivative(-e, 0.0, params)) / (2 * h)
    B = (derivative(np.zeros(4), h, params) - derivative(np.zeros(4), -h, params)) / (2 * h)
    return A, B.reshape(4, 1)


def test_jacobian_at_upright_is_the_physical_models_A_c_B_c_to_1e_9():
    params = twin_params()
    A, B = jacobian(params)
    Ac, Bc, _, _ = physical_continuous_matrices(table(params))
    assert np.max(np.abs(A - Ac)) <= 1e-9 * np.max(np.abs(Ac))
    assert np.max(np.abs(B - Bc)) <= 1e-9 * np.max(np.abs(Bc))


def test_zoh_of_the_jacobian_is_the_discrete_physical_model_and_the_rk4_step_map_matches_it():
    params = twin_params()
    A, B = jacobian(params)
    Ad, Bd = zero_order_hold(A, B, params["sample_time"])
    physical = build_model(params, "physical")
    assert np.max(np.abs(Ad - physical.A)) <= 1e-9 * np.max(np.abs(physical.A))
    assert np.max(np.abs(Bd[:, 0] - physical.B)) <= 1e-9 * np.max(np.abs(physical.B))
    # the model the nonlinear family hands the LQG is that same discrete system
    linear = build_model(params, "nonlinear")
    np.testing.assert_allclose(linear.A, physical.A, rtol=0, atol=1e-12)
    # one RK4 period from a tiny state: x(k+1) ≈ A_d x (RK4 truncation and the cubic terms only)
    plant = NonlinearWheelPlant({**params, "physical.initial_state": (1e-6, 2e-6, -1e-6, 3e-6)}, 0.0)
    x0 = plant.x[0].copy()
    plant.step(np.array([0.0]))
    np.testing.assert_allclose(plant.x[0], physical.A @ x0, rtol=0, atol=1e-12)


def test_free_fall_matches_solve_ivp_at_rtol_1e_11_within_1e_7_rad():
    x0 = (0.2, 0.0, 0.0, 0.0)
    params = twin_params(**{"physical.initial_state": x0, "true_dead_zone": 0.0})
    plant = build_plant(build_config(dict(params)))
    steps = 50                                                     # 0.5 s
    theta = []
    for _ in range(steps):
        plant.step(np.array([0.0]))
        theta.append(plant.x[0, 0])
    t = np.arange(1, steps + 1) * params["sample_time"]
    ref = solve_ivp(lambda _, x: derivative(x, 0.0, params), (0, t[-1]), x0, method="DOP853", rtol=1e-11,
                    atol=1e-13, t_eval=t)
    assert ref.success
    assert theta[-1] > 0.5                                         # it did fall (no ground in A.1–A.2)
    assert np.max(np.abs(np.array(theta) - ref.y[0])) < 1e-7


def test_energy_is_conserved_with_friction_and_input_off_and_decays_with_friction():
    x0 = (0.3, 0.0, 0.5, -2.0)
    free = twin_params(**{"physical.initial_state": x0, "physical.c": 0.0, "true_dead_zone": 0.0})

    def energies(params):
        plant = NonlinearWheelPlant(params, 0.0)
        e = [energy(plant.x, params)[0]]
        for _ in range(200):                                       # 2 s: the body falls and swings round
            plant.step(np.array([0.0]))
            e.append(energy(plant.x, params)[0])
        assert np.max(np.abs(plant.x[0, 0])) > 1.0
        return np.array(e)

    e4 = energies(free)
    e8 = energies({**free, "plant.substeps": 8})
    drift4, drift8 = np.max(np.abs(e4 - e4[0])), np.max(np.abs(e8 - e8[0]))
    assert drift4 < 1e-6 * np.max(np.abs(e4))
    assert drift8 < drift4 / 10                                    # RK4's h⁴: the drift is truncation only
    damped = {**free, "physical.c": 1e-3, "plant.coulomb_friction": 0.01, "plant.friction_velocity": 0.5}
    e = energies(damped)
    assert np.all(np.diff(e) < 0) and e[-1] < e[0] - 1e-3


def test_closed_loop_approaches_the_linear_one_as_theta0_goes_to_0():
    errors = []
    for theta0 in (0.1, 0.01, 0.001):
        common = {"simulation.t_end": 10.0, "extremum_seeker.start_time": -1.0, "true_dead_zone": 0.0,
                  "physical.initial_state": (theta0, 0.0, 0.0, 0.0)}
        linear = simulate(load_config([PHYSICAL], **common))
        twin = simulate(load_config([PHYSICAL], **common, **{"plant.model": "nonlinear",
                                                                "controller.design_model": "physical"}))
        errors.append(np.max(np.abs(twin["theta"] - linear["theta"])) / theta0)
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] < 0.02 * errors[0] and errors[2] < 1e-4     # relative error ∝ θ0²


def test_non_idealities_need_the_nonlinear_plant_and_refuse_stiff_friction():
    with pytest.raises(ConfigError, match="plant.encoder_counts.*needs plant.model: nonlinear"):
        build_config({"plant.encoder_counts": 1024})
    with pytest.raises(ConfigError, match="plant.friction_velocity.*too stiff"):
        build_config({"plant.model": "nonlinear", "plant.coulomb_friction": 0.1, "plant.friction_velocity": 0.01})
    with pytest.raises(ConfigError, match="measurement_noise_std.*not modelled"):
        build_config({"plant.model": "nonlinear", "measurement_noise_std": 0.01})


def test_asymmetric_dead_zone_and_input_delay_act_on_the_input():
    params = twin_params(**{"plant.dead_zone_positive": 2.0, "plant.dead_zone_negative": 1.0,
                            "plant.input_delay": 2})
    plant = NonlinearWheelPlant(params, 0.0)
    applied = [plant.step(np.array([u]))[0][0] for u in (3.0, -3.0, 1.5, -1.5, 0.0, 0.0)]
    # u_a(k) = D(u(k − 2)), D(u) = u − 2 above 2, u + 1 below −1, 0 between
    assert applied == [0.0, 0.0, 1.0, -2.0, 0.0, -0.5]


def test_encoder_quantises_phi_to_whole_counts():
    params = twin_params(**{"plant.encoder_counts": 1024, "physical.initial_state": (0.0, 0.1234, 0.0, 0.0)})
    plant = NonlinearWheelPlant(params, 0.0)
    q = 2 * np.pi / 1024
    y = plant.measure()[0]
    assert abs(y[0] / q - round(y[0] / q)) < 1e-9 and abs(y[0] - 0.1234) <= q / 2
    assert y[0] != 0.1234


def test_gyro_noise_and_bias_are_seeded_and_the_integrated_gyro_drifts_by_the_bias():
    settings = {"plant.gyro_noise_density": 1e-3, "plant.gyro_bias": 0.01, "plant.gyro_bias_walk": 1e-4,
                "plant.theta_source": "gyro", "physical.initial_state": (0.0, 0.0, 0.0, 0.0)}

    def gyro(seed):
        plant = NonlinearWheelPlant(twin_params(seed=seed, **settings), 0.0)
        out = []
        for _ in range(400):
            _, y, theta = plant.step(np.array([0.0]))
            out.append((y[0, 1] - plant.x[0, 2], theta[0]))
        return np.array(out), plant

    a, plant = gyro(1)
    b, _ = gyro(1)
    c, _ = gyro(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    error = a[:, 0]                                    # gyro − θ̇ before the step = b + n (θ̇ at k; x advanced)
    assert abs(np.mean(error) - 0.01) < 0.003          # the bias (σ per sample = 1e-3/√0.01 = 0.01)
    assert 0.007 < np.std(error) < 0.02
    # θ̂ is the integrated gyro: it drifts away from the true θ by ≈ b t
    assert abs(a[-1, 1] - plant.x[0, 0] - 0.01 * 4.0) < 0.02


def test_twin_object_path_equals_compiled_path_bit_for_bit_with_every_non_ideality_on():
    config = load_config([PHYSICAL, TWIN], **{"simulation.t_end": 30.0, "extremum_seeker.start_time": 10.0})
    objects = simulate(config, path="objects")
    compiled = simulate(config)
    assert compiled.extra["path"] == "compiled" and objects.extra["path"] == "objects"
    for name in objects.signals:
        assert np.array_equal(objects[name], compiled[name]), name
    assert np.any(compiled["delta_hat"] != 0.0)


def test_batched_twin_rows_are_the_single_runs():
    config = load_config([PHYSICAL, TWIN], **{"simulation.t_end": 20.0, "extremum_seeker.start_time": 5.0})
    starts = np.array([0.0, 1.0, 3.0])
    batch = simulate_batch(config, delta_hat_initial=starts)
    for i, start in enumerate(starts):
        single = simulate(config.with_overrides(**{"extremum_seeker.delta_hat_initial": float(start)}))
        assert np.array_equal(batch["theta"][i], single["theta"]) and np.array_equal(batch["u"][i], single["u"])


def test_plain_nonlinear_run_is_close_to_the_thesis_run_and_physical_runs_are_untouched():
    base = {"simulation.t_end": 300.0}
    linear = simulate(load_config([PHYSICAL], **base))
    twin = simulate(load_config([PHYSICAL], **base, **{"plant.model": "nonlinear"}))
    assert linear.extra["path"] == "compiled"
    assert abs(twin["delta_hat"][-1] - linear["delta_hat"][-1]) < 0.05
    amp_linear = np.abs(linear["theta"][15000:20000]).max()
    assert abs(np.abs(twin["theta"][15000:20000]).max() - amp_linear) < 0.02 * amp_linear


def test_study_sweeps_a_twin_non_ideality_one_run_per_value(tmp_path):
    import json

    from deadzone_es_ros.cli import main

    out = tmp_path / "study"
    assert main(["study", "input_delay", "--model", "physical", "--config", TWIN, "--values", "0,1",
                 "--t-end", "4", "--out", str(out)]) == 0
    rows = json.loads((out / "study.json").read_text())["rows"]
    assert [row["value"] for row in rows] == [0, 1]
    assert rows[0]["final_cost"] != rows[1]["final_cost"]


def test_the_real_time_driver_of_the_twin_reports_the_twins_own_applied_input():
    """The simulated driver's real-time shortcut (outputs computed before the deadline, D_δ(u)
    at it) would apply the symmetric D_δ: the twin's asymmetric, delayed actuator is stepped
    whole, so prepare() between steps changes no value (what the plant node publishes)."""
    from deadzone_es_ros.core.driver import SimulatedDriver

    config = load_config([PHYSICAL], **{"plant.model": "nonlinear", "plant.dead_zone_positive": 2.2,
                                        "plant.dead_zone_negative": 1.8, "plant.input_delay": 1})
    realtime, reference = SimulatedDriver(config), SimulatedDriver(config)
    assert not realtime.can_prepare
    for k in range(400):
        u = 4.0 * np.sin(0.05 * k)
        realtime.prepare()
        assert realtime.step(u) == reference.step(u)
