"""The e-nuvo WHEEL models of the thesis, as discrete state-space matrices, and the model registry.

* :func:`physical_model` — the physical-equation model (eqs 4.1–4.9, A.1–A.11), linearised
  and discretised by zero-order hold; E is built in the Appendix D form, which reproduces the
  printed A_c (eq 4.8) and the discrete A, B of §4.3.
* :func:`clmoesp_model` — the 5-state CL-MOESP identified model of §4.2.2, exactly as printed.

Both return a :class:`WheelModel`: the discrete system plus which state is the body angle θ.

:data:`MODELS` is the registry every tool reads (parameter choices, ``--model``, the nodes):
:func:`register_model` adds a family (e.g. a model identified from a recording) whose builder
reads its own ``<name>.*`` parameters. A model is plain matrices (:class:`DiscreteSystem`, the
attributes python-control's ``StateSpace`` has too): building one imports scipy only, never
python-control (a second of start-up a restarted plant node would pay; the LQG design imports it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class DiscreteSystem:
    """``x(k+1) = A x + B u, y = C x + D u`` with sample time ``dt`` (the fields of a discrete
    ``control.StateSpace``, which may stand in for it)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float


@dataclass(frozen=True)
class WheelModel:
    """A discrete plant ``x(k+1) = A x + B u, y = C x + D u`` and the index of θ in x."""

    name: str
    system: Any                 # DiscreteSystem (or a discrete control.StateSpace)
    theta_state: int
    output_names: tuple[str, ...]
    initial_state: tuple[float, ...]

    @property
    def A(self) -> np.ndarray:
        return np.asarray(self.system.A, dtype=float)

    @property
    def B(self) -> np.ndarray:
        return np.asarray(self.system.B, dtype=float).reshape(-1)

    @property
    def C(self) -> np.ndarray:
        return np.asarray(self.system.C, dtype=float)

    @property
    def D(self) -> np.ndarray:
        return np.asarray(self.system.D, dtype=float).reshape(-1)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def has_feedthrough(self) -> bool:
        return bool(np.any(self.D != 0.0))



def physical_continuous_matrices(p: Mapping[str, float]):
    """Continuous linearised model (A.10–A.11) from Table 4.1, E in the Appendix D form: (A, B, C, D).

    ``p`` holds the Table 4.1 symbols (M, m, J_p, J_t, J_m, l, r_t, c, K_t, gear_ratio,
    efficiency, gravity). States x = [θ φ θ̇ φ̇]ᵀ; outputs y = [φ θ̇]ᵀ (§4.2.1).
    """
    M, m, l, r_t = p["M"], p["m"], p["l"], p["r_t"]
    J_p, J_t, J_m, i = p["J_p"], p["J_t"], p["J_m"], p["gear_ratio"]
    wheel = (M + m) * r_t**2 + J_t
    ml_r = m * l * r_t
    # Rows: eq A.4 (wheel) and eq A.5 (body), columns multiply [θ̈ φ̈].
    E = np.array([[wheel + ml_r + i * J_m, wheel + i**2 * J_m],
                  [wheel + 2 * ml_r + m * l**2 + J_p + J_m, wheel + ml_r + i * J_m]])
    F = np.array([[0.0, p["c"]], [0.0, 0.0]])
    G = np.array([[0.0, 0.0], [-m * p["gravity"] * l, 0.0]])
    zeta = np.array([p["efficiency"] * i * p["K_t"], 0.0])
    E_inv = np.linalg.inv(E)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-E_inv @ G, -E_inv @ F]])
    # Appendix D: B = [0; 0; -inv(E) ζ] (the sign convention that gives eq 4.8's B_c).
    B = np.concatenate([np.zeros(2), -E_inv @ zeta]).reshape(4, 1)
    C = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return A, B, C, np.zeros((2, 1))


def physical_continuous(p: Mapping[str, float]):
    """The continuous linearised model (eq 4.8) as a python-control ``StateSpace``."""
    import control

    return control.ss(*physical_continuous_matrices(p))


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation: expm(dt [[A, B], [0, 0]]) = [[A_d, B_d], [0, I]], computed exactly as
    scipy's ``cont2discrete(method="zoh")`` does (what ``control.c2d`` calls), so the matrices are
    the same bits, with scipy.linalg only (scipy.signal costs a restarted plant ~0.6 s more)."""
    from scipy.linalg import expm

    n, m = A.shape[0], B.shape[1]
    em = np.vstack((np.hstack((A, B)), np.hstack((np.zeros((m, n)), np.zeros((m, m))))))
    ms = expm(dt * em)[:n, :]
    return ms[:, 0:n], ms[:, n:]


def physical_model(params: Mapping[str, Any]) -> WheelModel:
    """The physical-equation model discretised by ZOH at ``sample_time`` (§4.3)."""
    table = {key: params[f"physical.{key}"] for key in
             ("M", "m", "J_p", "J_t", "J_m", "l", "r_t", "c", "K_t", "gear_ratio", "efficiency", "gravity")}
    Ts = params["sample_time"]
    A, B, C, D = physical_continuous_matrices(table)
    Ad, Bd = zero_order_hold(A, B, Ts)
    discrete = DiscreteSystem(Ad, Bd, C, D, Ts)
    x0 = _vector(params, "physical.initial_state", 4)
    return WheelModel("physical", discrete, int(params["physical.theta_state"]), ("phi", "theta_dot"), x0)


def _vector(params: Mapping[str, Any], key: str, n: int) -> tuple[float, ...]:
    values = tuple(float(v) for v in params[key])
    if len(values) != n:
        raise ConfigError(f"parameter '{key}': expected {n} numbers (one per state), got {len(values)}")
    return values


def _matrix(params: Mapping[str, Any], key: str, rows: int, cols: int) -> np.ndarray:
    values = np.asarray(params[key], dtype=float)
    if values.size != rows * cols:
        raise ConfigError(f"parameter '{key}': expected {rows}x{cols} = {rows * cols} numbers, got {values.size}")
    return values.reshape(rows, cols)


def clmoesp_model(params: Mapping[str, Any]) -> WheelModel:
    """The CL-MOESP identified model of §4.2.2 (already discrete, D ≠ 0)."""
    return matrix_model(params, "clmoesp")


def matrix_model(params: Mapping[str, Any], prefix: str) -> WheelModel:
    """A discrete single-input model from the ``<prefix>.A/B/C/D/theta_state/initial_state``
    parameters (row-major matrices)."""
    n = int(round(np.sqrt(len(params[f"{prefix}.A"]))))
    if n * n != len(params[f"{prefix}.A"]):
        raise ConfigError(f"parameter '{prefix}.A': {len(params[f'{prefix}.A'])} numbers is not a square matrix")
    p = len(params[f"{prefix}.C"]) // n
    A = _matrix(params, f"{prefix}.A", n, n)
    B = _matrix(params, f"{prefix}.B", n, 1)
    C = _matrix(params, f"{prefix}.C", p, n)
    D = _matrix(params, f"{prefix}.D", p, 1)
    theta_state = int(params[f"{prefix}.theta_state"])
    if theta_state >= n:
        raise ConfigError(f"parameter '{prefix}.theta_state': {theta_state} is not a state of a {n}-state model")
    system = DiscreteSystem(A, B, C, D, params["sample_time"])
    x0 = _vector(params, f"{prefix}.initial_state", n)
    return WheelModel(prefix, system, theta_state, tuple(f"y{j + 1}" for j in range(p)), x0)


def identified_model(params: Mapping[str, Any]) -> WheelModel:
    """A model identified from a recording (``deadzone-es identify`` writes its parameters)."""
    return matrix_model(params, "identified")


@dataclass(frozen=True)
class ModelFamily:
    """A registered model: ``build(params)`` makes the :class:`WheelModel` from the flat
    parameter map (its own ``<name>.*`` keys and ``sample_time``)."""

    name: str
    build: Callable[[Mapping[str, Any]], WheelModel]
    description: str
    #: parameters the model comes with ({dotted name: value}): they replace the table's defaults
    #: whenever this model is the plant's (``plant.model``) and the user did not set them.
    presets: Mapping[str, Any] = field(default_factory=dict)
    #: its parameter files in config/, in load order (e.g. physical.yaml, then its overlay)
    files: tuple[str, ...] = ()
    #: a linear model of the thesis's experiment: ``study``, ``bench es`` (and its goal cases)
    #: and the Kalman-input study run on it (:func:`linear_models`)
    linear: bool = False


#: name -> family; the choices of ``plant.model`` and ``controller.design_model``.
MODELS: dict[str, ModelFamily] = {}


def register_model(name: str, build: Callable[[Mapping[str, Any]], WheelModel], description: str,
                   presets: Mapping[str, Any] | None = None, files: tuple[str, ...] = (),
                   linear: bool = False) -> None:
    """Add a model family to the registry (its parameters go into the parameter table:
    :func:`~deadzone_es_ros.core.parameter_spec.register_parameters`).

    ``presets`` are the values the model's experiment needs beyond the table's defaults (e.g. a
    tilt limit for states that are not in radians); :func:`model_presets` hands them out.
    ``files``: the parameter files of its experiment (the last one sets ``plant.model``);
    ``linear``: the model joins the thesis studies (:func:`linear_models`)."""
    if linear and not files:
        raise ConfigError(f"model {name!r}: a linear model names its parameter files")
    MODELS[name] = ModelFamily(name, build, description, dict(presets or {}), tuple(files), bool(linear))


def linear_models() -> tuple[str, ...]:
    """The registered linear models of the thesis's experiment, in registration order (physical,
    clmoesp, then those of :mod:`.extensions`): the list ``study --model``, ``bench es
    --models``, ``bench es --cases`` and the Kalman-input study run on."""
    return tuple(name for name, family in MODELS.items() if family.linear)


def model_files(name: str) -> tuple[str, ...]:
    """The parameter files (in config/) of linear model ``name``'s experiment."""
    return MODELS[name].files


def model_presets(name: Any) -> dict[str, Any]:
    """The parameter presets of model ``name`` (empty for an unknown name or a model without any).

    :func:`~deadzone_es_ros.core.parameters.check_parameters` (every offline tool, the bag
    reader) and the nodes' parameter declaration use them in place of the table's defaults for
    every parameter the user did not set, so ``--model clmoesp``, ``--config clmoesp.yaml`` and
    ``-p plant.model:=clmoesp`` give the same experiment."""
    family = MODELS.get(name) if isinstance(name, str) else None
    return dict(family.presets) if family is not None else {}


register_model("physical", physical_model, "physical-equation model, Table 4.1, ZOH at Ts (§4.2.1, §4.3)",
               files=("physical.yaml",), linear=True)
# The CL-MOESP experiment of §4.5: its identified states are not in radians (the start-up
# transient of x5 reaches ~1.4, beyond the 1 rad tilt stop), and K = 3, the thesis's gain, does
# not settle on this model while K = 1 converges (README table). extremum_seeker.edge_slope is
# the edge estimator's prior: its static map falls 0.0569 per unit of delta_hat below the edge
# (the table's default 0.025 is the physical model's 0.0249; docs/extremum_seeking.md).
register_model("clmoesp", clmoesp_model, "5-state CL-MOESP identified model as printed (§4.2.2)",
               presets={"tilt_limit": 10.0, "extremum_seeker.gain": 1.0, "extremum_seeker.edge_slope": 0.057},
               files=("physical.yaml", "clmoesp.yaml"), linear=True)
def nonlinear_model(params: Mapping[str, Any]) -> WheelModel:
    """The nonlinear twin's linearisation at upright, ZOH at Ts (:func:`.twin.linearised_model`):
    the plant itself is :class:`.twin.NonlinearWheelPlant` (A.1–A.2 by RK4)."""
    from .twin import linearised_model

    return linearised_model(params)


register_model("nonlinear", nonlinear_model,
               "nonlinear twin: A.1-A.2 by RK4 with plant.* non-idealities; as a design model, its "
               "linearisation at upright (= physical with no extra viscous friction)")
register_model("identified", identified_model,
               "model identified from a recorded bag by deadzone-es identify (CL-MOESP, Appendix B)")


def build_model(params: Mapping[str, Any], name: str) -> WheelModel:
    """The registered model ``name`` built from the flat parameter map."""
    family = MODELS.get(name)
    if family is None:
        raise ConfigError(f"model {name!r} is not one of {', '.join(MODELS)}")
    return family.build(params)


from . import extensions as _extensions  # noqa: E402  (its modules import this one)

_extensions.load()
