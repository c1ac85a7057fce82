"""LQG design (§4.3, Appendix D) and the controller step."""

import numpy as np
import pytest
import scipy.linalg

from deadzone_es_ros.io.parameter_files import load_config
from deadzone_es_ros.core.lqg import LqgController, design_lqg
from deadzone_es_ros.core.loop import plant_model

from .paths import CLMOESP, PHYSICAL


def _design(paths):
    model = plant_model(load_config(paths))
    return model, design_lqg(model, 1.0, 1.0, 1.0, 1e-4)


@pytest.mark.parametrize("paths", [[PHYSICAL], [PHYSICAL, CLMOESP]], ids=["physical", "clmoesp"])
def test_lqg_regulator_and_estimator_are_stable(paths):
    _, design = _design(paths)
    assert np.max(np.abs(design.closed_loop_poles)) < 1.0
    assert np.max(np.abs(design.estimator_poles)) < 1.0


def test_lqr_gain_solves_the_riccati_equation_of_eq_4_14():
    model, design = _design([PHYSICAL])
    A, B = model.A, model.B.reshape(-1, 1)
    S = scipy.linalg.solve_discrete_are(A, B, np.eye(4), np.eye(1))
    K = np.linalg.solve(B.T @ S @ B + 1.0, B.T @ S @ A).ravel()   # eq 4.13
    np.testing.assert_allclose(design.K, K, rtol=1e-8)


def test_kalman_gain_with_feedthrough_uses_noise_through_B_and_D():
    model, design = _design([PHYSICAL, CLMOESP])
    A, B, C, D = model.A, model.B.reshape(-1, 1), model.C, model.D.reshape(-1, 1)
    Qn, Rn, Nn = B @ B.T, 1e-4 * np.eye(2) + D @ D.T, B @ D.T
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Qn, Rn, s=Nn)
    L = (A @ P @ C.T + Nn) @ np.linalg.inv(C @ P @ C.T + Rn)
    np.testing.assert_allclose(design.L, L, rtol=1e-6, atol=1e-10)


def test_current_form_is_refused_for_a_model_with_feedthrough():
    _, design = _design([PHYSICAL, CLMOESP])
    with pytest.raises(ValueError, match="feedthrough"):
        LqgController(design, "current")


def test_predictive_estimate_converges_to_the_plant_state_without_dead_zone():
    model, design = _design([PHYSICAL])
    controller = LqgController(design, "predictive", "applied")
    x = np.array([0.01, 0.0, 0.0, 0.0])
    for _ in range(3000):
        u = controller.command(np.zeros(1))
        y = model.C @ x
        controller.update(y[None, :], u, u)
        x = model.A @ x + model.B * u[0]
    assert np.max(np.abs(controller.x_hat[0] - x)) < 1e-6
    assert np.max(np.abs(x)) < 1e-4   # and the loop regulates the state to 0


@pytest.mark.parametrize("paths", [[PHYSICAL], [PHYSICAL, CLMOESP]], ids=["physical", "clmoesp"])
def test_the_design_gives_python_controls_gains_bit_for_bit(paths):
    # The nodes no longer import python-control; the gains, and so every thesis number, must not move.
    import control

    model, design = _design(paths)
    A, B, C, D = model.A, model.B.reshape(-1, 1), model.C, model.D.reshape(-1, 1)
    n, p = A.shape[0], C.shape[0]
    K, _, _ = control.dlqr(A, B, np.eye(n), np.array([[1.0]]), method="scipy")
    W = np.array([[1.0]])
    Rn = 1e-4 * np.eye(p) + D @ W @ D.T
    P, _, _ = control.dare(A.T, C.T, B @ W @ B.T, Rn, B @ W @ D.T, method="scipy")
    innovation = C @ P @ C.T + Rn
    assert np.array_equal(design.K, np.asarray(K).reshape(-1))
    assert np.array_equal(design.L, (A @ P @ C.T + B @ W @ D.T) @ np.linalg.inv(innovation))
    assert np.array_equal(design.M, P @ C.T @ np.linalg.inv(innovation))


@pytest.mark.parametrize("paths", [[PHYSICAL], [PHYSICAL, CLMOESP]], ids=["physical", "clmoesp"])
def test_compensator_model_input_is_the_applied_input_when_the_compensator_is_matched(paths):
    """kalman_input compensator_model feeds D_δ̂(u): with δ̂ = δ (ES off, δ̂0 = true δ) and no
    saturation it is the plant's D_δ(u) bit for bit, so the run equals the applied run; with
    δ̂ ≠ δ it is not (it never sees the plant's input)."""
    from deadzone_es_ros.core.simulation import simulate

    def run(kalman_input, delta_hat0):
        return simulate(load_config(paths, **{"controller.kalman_input": kalman_input, "simulation.t_end": 30.0,
                                              "extremum_seeker.start_time": -1.0,
                                              "extremum_seeker.delta_hat_initial": delta_hat0}))

    matched = run("compensator_model", 2.0)
    assert np.abs(matched["u"]).max() < matched.config.plant.actuator_limit
    for name in ("theta", "u", "u_applied", "cost"):
        assert np.array_equal(matched[name], run("applied", 2.0)[name]), name
    assert not np.array_equal(run("compensator_model", 1.0)["theta"], run("applied", 1.0)["theta"])
    assert not np.array_equal(run("compensator_model", 2.0)["theta"], run("command", 2.0)["theta"])


def test_compensator_model_feeds_the_filter_the_dead_zone_of_the_command_with_its_delta():
    from deadzone_es_ros.core.dead_zone import dead_zone

    model, design = _design([PHYSICAL])
    fed = {}
    for kalman_input in ("compensator_model", "command", "applied"):
        controller = LqgController(design, kalman_input=kalman_input)
        controller.x_hat[:] = [0.02, -0.1, 0.3, 0.05]
        u = controller.command(np.array([1.5]))
        controller.update(np.array([[0.01]]), u, np.array([7.0]))
        fed[kalman_input] = controller.x_hat.copy()
    reference = LqgController(design, kalman_input="applied")
    reference.x_hat[:] = [0.02, -0.1, 0.3, 0.05]
    u = reference.command(np.array([1.5]))
    reference.update(np.array([[0.01]]), u, dead_zone(u, 1.5))
    assert np.array_equal(fed["compensator_model"], reference.x_hat)
    assert not np.array_equal(fed["compensator_model"], fed["command"])
    assert not np.array_equal(fed["compensator_model"], fed["applied"])
