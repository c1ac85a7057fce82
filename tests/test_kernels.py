"""The compiled scalar kernels (core/kernels.py) compute exactly what the step objects compute.

The nodes step the objects (WheelPlant, LqgController, ExtremumSeeker + MoppEstimator); the
offline simulator runs the compiled kernels when it can. Lockstep ≡ offline bit for bit rests
on these tests: compiled ≡ objects, and interpreted kernels ≡ compiled kernels.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from deadzone_es_ros.core import kernels
from deadzone_es_ros.core.simulation import SIGNALS, build_loop, run_compiled, run_loop, simulate, simulate_batch
from deadzone_es_ros.io.parameter_files import load_config
from tests.paths import CLMOESP, PHYSICAL, ROOT

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")

#: ≥ 20 000 steps with the ES active (from 50 s to 260 s).
ES_ACTIVE = {"simulation.t_end": 260.0, "extremum_seeker.start_time": 50.0}
MODELS = {"physical": [PHYSICAL], "clmoesp": [PHYSICAL, CLMOESP]}
#: A finite actuator limit that saturates u now and then (a few hundred steps) and still
#: balances (the CL-MOESP model's input has other units).
SATURATING = {"physical": 2.5, "clmoesp": 6.0}
#: Runs that fall over (and stop at the tilt limit), compared up to the stop: the CL-MOESP loop
#: with the command fed to the Kalman filter diverges (README, Design); on the physical model
#: the predictive filter fed the command needs u up to ~9.6, so a 2.5 limit tips it over.
#: compensator_model feeds D_δ̂(u), which is u while δ̂ = 0 (the thesis's δ̂(0), before the ES
#: starts): it falls where command falls (docs/kalman_input.md).
FALLS = {(model, kalman, "predictive", limit)
         for kalman in ("command", "compensator_model")
         for model, limit in (("clmoesp", "saturating"), ("clmoesp", "unlimited"), ("physical", "saturating"))}


def _assert_same_run(compiled, objects):
    assert compiled.extra["path"] == "compiled" and objects.extra["path"] == "objects"
    assert compiled.steps == objects.steps and compiled.stopped_reason == objects.stopped_reason
    for name in (*SIGNALS, "y"):
        a, b = compiled[name], objects[name]
        assert a.shape == b.shape, name
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        assert same.all(), f"{name} first differs at {np.argwhere(~same)[0]}: {a[~same][0]!r} vs {b[~same][0]!r}"


def _cases():
    for model in MODELS:
        for fill in ("continuous", "restart"):
            for form in ("predictive", "current"):
                if model == "clmoesp" and form == "current":
                    continue        # refused: the CL-MOESP model has feedthrough (an algebraic loop)
                for kalman in ("applied", "command", "compensator_model"):
                    for limit in ("saturating", "unlimited"):
                        yield pytest.param(model, fill, form, kalman, limit,
                                           id=f"{model}-{fill}-{form}-{kalman}-{limit}")


@pytest.mark.parametrize("model, fill, form, kalman, limit", list(_cases()))
def test_compiled_run_equals_the_object_run_bit_for_bit(model, fill, form, kalman, limit):
    overrides = {**ES_ACTIVE, "extremum_seeker.mopp_fill": fill, "controller.estimator_form": form,
                 "controller.kalman_input": kalman}
    if limit == "saturating":
        overrides["actuator_limit"] = SATURATING[model]
    config = load_config(MODELS[model], **overrides)
    compiled = simulate(config)
    objects = simulate(config, path="objects")
    _assert_same_run(compiled, objects)
    if (model, kalman, form, limit) in FALLS:
        assert compiled.stopped_reason is not None
        return
    # The whole run, with ≥ 20 000 steps of ES: δ̂ moved, ξ ≠ 0; the limit did saturate u.
    assert compiled.steps == config.steps and compiled.steps - config.seeker.start_step >= 20_000
    assert np.ptp(compiled["delta_hat"]) > 0.1 and np.any(compiled["gradient"] != 0.0)
    if limit == "saturating":
        assert np.count_nonzero(np.abs(compiled["u"]) > SATURATING[model]) > 0


def test_a_tilt_stop_happens_at_the_same_step_with_the_same_reason():
    # CL-MOESP with the command as the Kalman input diverges (README, Design).
    config = load_config([PHYSICAL, CLMOESP], **{"controller.kalman_input": "command", "simulation.t_end": 50.0})
    compiled, objects = simulate(config), simulate(config, path="objects")
    assert compiled.stopped_reason is not None and compiled.steps < config.steps
    _assert_same_run(compiled, objects)


def test_a_batch_runs_compiled_row_by_row_and_equals_the_object_batch():
    config = load_config([PHYSICAL], **{"simulation.t_end": 120.0, "extremum_seeker.start_time": 20.0,
                                        "actuator_limit": 3.0})
    rows = {"gain": np.array([0.5, 3.0, 8.0]), "delta_hat_initial": np.array([0.0, 1.0, 4.0]),
            "true_dead_zone": np.array([1.5, 2.0, 2.5]), "amplitude": np.array([0.05, 0.0625, 0.1])}
    compiled = simulate_batch(config, **rows)
    assert compiled.steps == config.steps and np.abs(compiled["u"][2]).max() > 3.0    # row 2 saturates
    _assert_same_run(compiled, simulate_batch(config, **rows, path="objects"))


def test_a_batch_of_many_rows_equals_the_object_batch_whose_products_then_loop_over_terms():
    config = load_config([PHYSICAL, CLMOESP], **{"simulation.t_end": 60.0, "extremum_seeker.start_time": 10.0})
    gains = np.linspace(0.2, 3.0, 12)             # > 8 rows: the objects' other ordered-product form
    compiled = simulate_batch(config, gain=gains)
    assert compiled.steps == config.steps
    _assert_same_run(compiled, simulate_batch(config, gain=gains, path="objects"))


@pytest.mark.parametrize("rows", [1, 3, 8, 9, 64])
def test_ordered_products_add_the_terms_left_to_right_whatever_the_batch(rows):
    from deadzone_es_ros.core.plant import ordered_dot, ordered_product

    rng = np.random.default_rng(rows)
    for m, q in ((4, 6), (5, 7), (2, 4), (1, 3)):
        x, Mt = rng.normal(size=(rows, m)) * 10.0 ** rng.integers(-8, 8, (rows, m)), rng.normal(size=(m, q))
        want = np.empty((rows, q))
        dot = np.empty(rows)
        for b in range(rows):
            for i in range(q):
                want[b, i] = kernels._row_product.py_func(Mt.T, i, x[b])
            dot[b] = kernels._dot.py_func(Mt[:, 0], x[b])
        assert np.array_equal(ordered_product(x, Mt), want)
        assert np.array_equal(ordered_dot(x, Mt[:, 0].copy()), dot)


def test_a_batch_stops_at_the_first_row_that_goes_nan_as_the_object_batch_does():
    config = load_config([PHYSICAL, CLMOESP], **{"controller.kalman_input": "command", "simulation.t_end": 30.0})
    gains = np.array([1.0, 2.0])
    compiled, objects = simulate_batch(config, gain=gains), simulate_batch(config, gain=gains, path="objects")
    assert compiled.stopped_reason is not None
    _assert_same_run(compiled, objects)


def test_an_identification_excitation_runs_compiled_and_equals_the_objects():
    for kind in ("prbs", "multisine"):
        config = load_config([PHYSICAL], **{"simulation.t_end": 60.0, "extremum_seeker.start_time": 10.0,
                                            "excitation.kind": kind, "excitation.amplitude": 0.3,
                                            "excitation.start_time": 5.0})
        compiled = simulate(config)
        assert np.any(compiled["excitation"] != 0.0)
        _assert_same_run(compiled, simulate(config, path="objects"))


@pytest.mark.parametrize("overrides, why", [
    ({"extremum_seeker.estimator": "hpf"}, "'hpf' gradient estimator"),
    ({"measurement_noise_std": 1e-3}, "noise"),
])
def test_unsupported_configurations_fall_back_to_the_objects_and_say_why(overrides, why):
    result = simulate(load_config([PHYSICAL], **{"simulation.t_end": 5.0, **overrides}))
    assert result.extra["path"] == "objects" and why in result.extra["objects_reason"]


def test_the_compiled_path_leaves_the_step_objects_where_they_were():
    config = load_config([PHYSICAL], **{"simulation.t_end": 10.0})
    plant, controller, seeker = build_loop(config)
    before = (plant.x.copy(), controller.x_hat.copy(), seeker.delta_hat.copy(), seeker._cost.buffer.copy())
    run_compiled(plant, controller, seeker, config.steps)
    after = (plant.x, controller.x_hat, seeker.delta_hat, seeker._cost.buffer)
    assert all(np.array_equal(a, b) for a, b in zip(before, after))
    assert seeker.k == 0


def test_the_compiled_path_continues_from_the_objects_state_as_the_objects_would():
    """Half a run on the objects, the rest compiled from their state ≡ the whole run on the objects."""
    config = load_config([PHYSICAL], **{"simulation.t_end": 60.0, "extremum_seeker.start_time": 10.0})
    whole, _, _ = run_loop(*build_loop(config), config.steps)
    plant, controller, seeker = build_loop(config)
    first, _, _ = run_loop(plant, controller, seeker, 2_345)
    rest, _, _ = run_compiled(plant, controller, seeker, config.steps - 2_345)
    for name in SIGNALS:
        assert np.array_equal(np.concatenate([first[name], rest[name]], axis=1), whole[name]), name


# -- interpreted ≡ compiled ----------------------------------------------------------------------------
def _special_values(rng, size):
    values = rng.normal(0.0, 3.0, size)
    values[:8] = [0.0, -0.0, np.nan, np.inf, -np.inf, 2.0, -2.0, 1e-300]
    return values


def test_the_elementwise_helpers_follow_numpy_including_nan_and_signed_zero():
    rng = np.random.default_rng(1)
    a, b = _special_values(rng, 64), _special_values(rng, 64)[::-1].copy()
    for kernel, reference in ((kernels._maximum, np.maximum), (kernels._minimum, np.minimum)):
        for fn in (kernel, kernel.py_func):
            got = np.array([fn(x, y) for x, y in zip(a, b)])
            want = reference(a, b)
            assert np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got), np.signbit(want))
    for fn in (kernels._sign, kernels._sign.py_func):
        got = np.array([fn(x) for x in a])
        assert np.array_equal(got, np.sign(a), equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(np.sign(a)))


def _arguments(config, steps):
    """The arguments run_compiled passes, captured by swapping kernels.run_rows for a recorder."""
    captured = {}

    def capture(*args):
        captured["args"] = args
        return steps, -1

    original = kernels.run_rows
    kernels.run_rows = capture
    try:
        run_compiled(*build_loop(config), steps)
    finally:
        kernels.run_rows = original
    return captured["args"]


def _copy(args):
    return [a.copy() if isinstance(a, np.ndarray) else a for a in args]


def test_the_interpreted_fused_loop_equals_the_compiled_one():
    config = load_config([PHYSICAL, CLMOESP], **{"simulation.t_end": 60.0, "extremum_seeker.start_time": 5.0,
                                                 "actuator_limit": SATURATING["clmoesp"]})
    args = _arguments(config, config.steps)
    compiled_args, interpreted_args = _copy(args), _copy(args)
    assert kernels.run_rows(*compiled_args) == kernels.run_rows.py_func(*interpreted_args) == (config.steps, -1)
    for a, b in zip(compiled_args, interpreted_args):
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True)


_INTERPRETED_SCRIPT = """
import json, sys
import numpy as np
from deadzone_es_ros.core import kernels
from deadzone_es_ros.core.simulation import build_loop, run_compiled
from deadzone_es_ros.io.parameter_files import load_config
assert not kernels.COMPILED and not hasattr(kernels.run_rows, "py_func")
config = load_config(json.loads(sys.argv[1]), **json.loads(sys.argv[2]))
signals, steps, reason = run_compiled(*build_loop(config), config.steps)
np.savez(sys.argv[3], **signals)
"""


@pytest.mark.parametrize("model", list(MODELS))
def test_the_kernels_without_numba_give_the_compiled_numbers(model, tmp_path):
    """DEADZONE_ES_NUMBA=0: every kernel is plain Python (what runs where numba is missing)."""
    overrides = {"simulation.t_end": 210.0, "extremum_seeker.start_time": 5.0, "actuator_limit": SATURATING[model],
                 "extremum_seeker.mopp_fill": "restart"}
    out = tmp_path / "interpreted.npz"
    env = {**os.environ, "DEADZONE_ES_NUMBA": "0"}
    subprocess.run([sys.executable, "-c", _INTERPRETED_SCRIPT, json.dumps(MODELS[model]), json.dumps(overrides),
                    str(out)], check=True, env=env, cwd=ROOT)
    config = load_config(MODELS[model], **overrides)
    compiled, _, _ = run_compiled(*build_loop(config), config.steps)
    interpreted = np.load(out)
    assert compiled["theta"].shape[1] == config.steps and config.steps - config.seeker.start_step >= 20_000
    for name in (*SIGNALS, "y"):
        assert np.array_equal(interpreted[name], compiled[name], equal_nan=True), name


# -- no writable cache ---------------------------------------------------------------------------------
_CACHE_SCRIPT = """
import numpy as np
from deadzone_es_ros.core import kernels
from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.io.parameter_files import load_config
import deadzone_es_ros
print(deadzone_es_ros.__file__)
result = simulate(load_config([{physical!r}], **{{"simulation.t_end": 30.0, "extremum_seeker.start_time": 5.0}}))
print(result.extra["path"], repr(float(result["delta_hat"][-1])), kernels.CACHE_PROBLEM is not None)
"""


def _read_only_copy(tmp_path):
    """A copy of the package whose kernels' in-tree cache directory cannot be created (its
    ``__pycache__`` is a file: tests run as root here, and root writes into a chmod-ed directory)."""
    tree = tmp_path / "tree"
    shutil.copytree(os.path.join(ROOT, "deadzone_es_ros"), tree / "deadzone_es_ros",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (tree / "deadzone_es_ros" / "core" / "__pycache__").write_text("not a directory\n")
    for path, dirs, files in os.walk(tree):
        for name in files:
            os.chmod(os.path.join(path, name), 0o444)
        os.chmod(path, 0o555)
    return tree


def _run_in(tree, cache_home):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "DEADZONE_ES_NUMBA")}
    env.update(PYTHONPATH=str(tree), XDG_CACHE_HOME=str(cache_home), PYTHONDONTWRITEBYTECODE="1",
               MPLCONFIGDIR=str(tree.parent / "matplotlib"))       # matplotlib's own cache: not under test
    proc = subprocess.run([sys.executable, "-c", _CACHE_SCRIPT.format(physical=PHYSICAL)], env=env,
                          cwd=str(tree), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stdout.split("\n")
    assert lines[0].startswith(str(tree))                     # the copy ran, not the work tree
    return lines[1].split(), proc.stderr


def test_a_read_only_package_caches_the_kernels_in_the_user_cache_directory(tmp_path):
    tree, cache = _read_only_copy(tmp_path), tmp_path / "cache"
    (path, delta_hat, problem), stderr = _run_in(tree, cache)
    reference = simulate(load_config([PHYSICAL], **{"simulation.t_end": 30.0, "extremum_seeker.start_time": 5.0}))
    assert path == "compiled" and problem == "False" and stderr.strip() == ""
    assert float(delta_hat) == float(reference["delta_hat"][-1])
    assert any(name.endswith(".nbi") for _, _, files in os.walk(cache / "numba") for name in files)
    (path, delta_hat2, _), _ = _run_in(tree, cache)              # second process: loads that cache
    assert path == "compiled" and delta_hat2 == delta_hat


def test_without_any_writable_cache_the_kernels_compile_in_process_with_one_log_line(tmp_path):
    tree = _read_only_copy(tmp_path)
    blocker = tmp_path / "blocker"
    blocker.write_text("a file: no directory can be made under it\n")
    (path, delta_hat, problem), stderr = _run_in(tree, blocker / "cache")
    assert path == "compiled" and problem == "True"
    assert len(stderr.strip().splitlines()) == 1 and "cannot cache" in stderr
