"""Experiment configuration: one table of parameters shared by the offline tools and the nodes.

The files in ``config/`` are ROS 2 parameter files (``<node>: ros__parameters: …``). The
offline tools read them with :func:`load_parameter_files` (later files override earlier
ones, as repeated ``--params-file`` do in rcl); the nodes get the same values from rcl and
declare each parameter from :data:`PARAMETERS`, which carries its description and range.
:func:`build_config` validates the flat ``{name: value}`` map and raises
:class:`ConfigError` naming the offending parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Iterable, Mapping

import yaml


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type or out of range; the message names it."""


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: its type (``double``, ``integer``, ``string``, ``double_array``) and range."""

    name: str
    kind: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    nodes: tuple[str, ...] = ("plant", "controller", "extremum_seeker")


_ALL = ("plant", "controller", "extremum_seeker")
_PLANT_CTRL = ("plant", "controller")
_ES = ("extremum_seeker",)
_INF = math.inf

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("model", "string", "plant model: physical (Table 4.1) or clmoesp (§4.2.2)",
                  choices=("physical", "clmoesp"), nodes=_PLANT_CTRL),
    ParameterSpec("sample_time", "double", "sampling period Ts [s]", 0.0, 1.0, True),
    ParameterSpec("true_dead_zone", "double", "dead-zone δ of the actuator [A]", 0.0, 100.0,
                  nodes=("plant",)),
    ParameterSpec("tilt_limit", "double", "|θ| [rad] at which the plant stops the run", 0.0, 10.0,
                  True, nodes=("plant",)),
    ParameterSpec("process_noise_std", "double", "std of optional plant input noise", 0.0, 100.0,
                  nodes=("plant",)),
    ParameterSpec("measurement_noise_std", "double", "std of optional sensor noise", 0.0, 100.0,
                  nodes=("plant",)),
    ParameterSpec("seed", "integer", "seed of the optional noise", 0, 2**31 - 1, nodes=("plant",)),
    # Table 4.1
    ParameterSpec("physical.M", "double", "wheel mass M [kg]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.m", "double", "body mass m [kg]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.J_p", "double", "body inertia J_p [kg m^2]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.J_t", "double", "wheel inertia J_t [kg m^2]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.J_m", "double", "motor inertia J_m [kg m^2]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.l", "double", "axle to body centre of mass l [m]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.r_t", "double", "wheel radius r_t [m]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.c", "double", "viscous friction c [N m s]", 0.0, _INF, nodes=_PLANT_CTRL),
    ParameterSpec("physical.K_t", "double", "torque constant K_t [N m/A]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.gear_ratio", "double", "gear ratio i", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.efficiency", "double", "gear efficiency eta", 0.0, 1.0, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.gravity", "double", "gravity g [m/s^2]", 0.0, _INF, True, nodes=_PLANT_CTRL),
    ParameterSpec("physical.theta_state", "integer", "index of theta in the physical model state", 0, 3,
                  nodes=_PLANT_CTRL),
    ParameterSpec("physical.initial_state", "double_array", "x(0) of the physical model [theta phi dtheta dphi]",
                  nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.A", "double_array", "CL-MOESP A, row-major n x n", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.B", "double_array", "CL-MOESP B, n x 1", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.C", "double_array", "CL-MOESP C, row-major p x n", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.D", "double_array", "CL-MOESP D, p x 1", nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.theta_state", "integer", "index of theta in the CL-MOESP state", 0, 63,
                  nodes=_PLANT_CTRL),
    ParameterSpec("clmoesp.initial_state", "double_array", "x(0) of the CL-MOESP model", nodes=_PLANT_CTRL),
    # LQG, §4.3
    ParameterSpec("controller.state_weight", "double", "LQR state weight q (Q = q I)", 0.0, _INF, True,
                  nodes=("controller",)),
    ParameterSpec("controller.input_weight", "double", "LQR input weight R", 0.0, _INF, True,
                  nodes=("controller",)),
    ParameterSpec("controller.process_noise_cov", "double", "Kalman process noise covariance W", 0.0, _INF,
                  True, nodes=("controller",)),
    ParameterSpec("controller.measurement_noise_cov", "double", "Kalman measurement noise V = v I", 0.0,
                  _INF, True, nodes=("controller",)),
    ParameterSpec("controller.estimator_form", "string", "Kalman estimator form",
                  choices=("predictive", "current"), nodes=("controller",)),
    ParameterSpec("controller.kalman_input", "string",
                  "input fed to the Kalman filter: applied = D_delta(u) received by the plant, command = u",
                  choices=("applied", "command"), nodes=("controller",)),
    # extremum seeker, §3.1 / §4.4.2
    ParameterSpec("extremum_seeker.amplitude", "double", "dither amplitude a", 0.0, 100.0, True, nodes=_ES),
    ParameterSpec("extremum_seeker.period", "integer", "dither and MOPP period L [samples]", 2, 10**7,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.gain", "double", "integrator gain K", 0.0, 1e6, nodes=_ES),
    ParameterSpec("extremum_seeker.phase", "integer", "demodulation phase phi [samples]", 0, 10**7, nodes=_ES),
    ParameterSpec("extremum_seeker.cost_window", "integer", "RMS cost window N [samples]", 1, 10**7,
                  nodes=_ES),
    ParameterSpec("extremum_seeker.start_time", "double", "ES on at this time [s]; negative = never",
                  -1e7, 1e7, nodes=_ES),
    ParameterSpec("extremum_seeker.delta_hat_initial", "double", "initial estimate delta_hat(0)", -100.0,
                  100.0, nodes=_ES),
    ParameterSpec("extremum_seeker.delta_hat_min", "double", "lower anti-windup bound on delta_hat",
                  -100.0, 100.0, nodes=_ES),
    ParameterSpec("extremum_seeker.delta_hat_max", "double", "upper anti-windup bound on delta_hat",
                  -100.0, 100.0, nodes=_ES),
    ParameterSpec("extremum_seeker.mopp_fill", "string",
                  "MOPP window policy: continuous (fills from k = 0) or restart (empty at ES start)",
                  choices=("continuous", "restart"), nodes=_ES),
    ParameterSpec("extremum_seeker.stale_periods", "integer",
                  "theta silent for this many periods freezes adaptation", 1, 10**6, nodes=_ES),
    ParameterSpec("simulation.t_end", "double", "length of a run [s]", 0.0, 1e7, True, nodes=("plant",)),
)

SPECS: dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


def specs_for(node: str) -> tuple[ParameterSpec, ...]:
    """The parameters a node declares."""
    return tuple(spec for spec in PARAMETERS if node in spec.nodes)


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            _flatten(name + ".", value, out)
        else:
            out[name] = value


def parse_parameter_yaml(text: str, source: str = "<string>") -> dict[str, Any]:
    """Flatten every ``ros__parameters`` block of a ROS 2 parameter file into dotted names."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {exc}") from None
    if not isinstance(document, Mapping):
        raise ConfigError(f"{source}: expected '<node>: ros__parameters: …' mappings")
    flat: dict[str, Any] = {}
    found = False
    for node_name, body in document.items():
        if isinstance(body, Mapping) and isinstance(body.get("ros__parameters"), Mapping):
            found = True
            _flatten("", body["ros__parameters"], flat)
    if not found:
        raise ConfigError(f"{source}: no 'ros__parameters' block found")
    return flat


def load_parameter_files(paths: Iterable[str]) -> dict[str, Any]:
    """Read and merge ROS 2 parameter files; later files override earlier ones."""
    merged: dict[str, Any] = {}
    paths = list(paths)
    if not paths:
        raise ConfigError("no configuration file given (--config FILE)")
    for path in paths:
        try:
            with open(path, encoding="utf-8") as handle:
                text = handle.read()
        except OSError as exc:
            raise ConfigError(f"cannot read configuration '{path}': {exc.strerror}") from None
        merged.update(parse_parameter_yaml(text, path))
    return merged


def check_value(spec: ParameterSpec, value: Any) -> Any:
    """Type- and range-check one value; return it normalised (float/int/str/tuple)."""
    where = f"parameter '{spec.name}'"
    if spec.kind == "string":
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise ConfigError(f"{where}: {value!r} is not one of {', '.join(spec.choices)}")
        return value
    if spec.kind == "double_array":
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f"{where}: expected a non-empty list of numbers, got {value!r}")
        items = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                raise ConfigError(f"{where}: every entry must be a finite number, got {item!r}")
            if isinstance(item, int):
                raise ConfigError(f"{where}: write {item}.0, not {item}: rcl reads a list with an integer "
                                  "entry as an integer array")
            items.append(float(item))
        return tuple(items)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if spec.kind == "double" and isinstance(value, int):
        # rcl types an unquoted 3 as an integer and the node would refuse it: refuse it here too.
        raise ConfigError(f"{where}: write {value}.0, not {value}: a double parameter needs a decimal point")
    if spec.kind == "integer":
        if isinstance(value, float):
            if not value.is_integer():
                raise ConfigError(f"{where}: must be an integer number of samples, got {value!r}")
            value = int(value)
    else:
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    low, high = spec.minimum, spec.maximum
    if low is not None and (value < low or (spec.exclusive_minimum and value == low)):
        relation = ">" if spec.exclusive_minimum else ">="
        raise ConfigError(f"{where}: must be {relation} {low:g}, got {value!r}")
    if high is not None and value > high:
        raise ConfigError(f"{where}: must be <= {high:g}, got {value!r}")
    return value


@dataclass(frozen=True)
class ExtremumSeekerConfig:
    """Settings of the discrete MOPP extremum seeker (§3.1, §4.4.2)."""

    amplitude: float
    period: int
    gain: float
    phase: int
    cost_window: int
    start_step: int          # first step with dither and integrator on; -1 = never
    delta_hat_initial: float
    delta_hat_min: float
    delta_hat_max: float
    mopp_fill: str
    stale_periods: int


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment: the flat parameter map plus the typed views the core uses."""

    parameters: Mapping[str, Any] = field(repr=False)
    model: str
    sample_time: float
    true_dead_zone: float
    tilt_limit: float
    process_noise_std: float
    measurement_noise_std: float
    seed: int
    state_weight: float
    input_weight: float
    process_noise_cov: float
    measurement_noise_cov: float
    estimator_form: str
    kalman_input: str
    seeker: ExtremumSeekerConfig
    t_end: float

    @property
    def steps(self) -> int:
        return int(round(self.t_end / self.sample_time))

    def with_overrides(self, **values: Any) -> "ExperimentConfig":
        """Re-validate with some parameters replaced (command-line overrides)."""
        params = dict(self.parameters)
        params.update({k: v for k, v in values.items() if v is not None})
        return build_config(params)


def build_config(params: Mapping[str, Any], required: Iterable[str] | None = None) -> ExperimentConfig:
    """Validate a flat parameter map and build an :class:`ExperimentConfig`.

    Raises :class:`ConfigError` with a message naming the parameter at fault.
    """
    names = list(required) if required is not None else [spec.name for spec in PARAMETERS]
    values: dict[str, Any] = dict(params)
    for name in names:
        if name not in params:
            raise ConfigError(f"parameter '{name}' is missing ({SPECS[name].description})")
        values[name] = check_value(SPECS[name], params[name])
    for name in params:
        if name not in SPECS:
            raise ConfigError(f"parameter '{name}' is unknown")
    return _assemble(values)


def build_seeker_config(v: Mapping[str, Any]) -> ExtremumSeekerConfig:
    """The extremum seeker's settings from checked values (``sample_time`` and ``extremum_seeker.*``)."""
    period, window = v["extremum_seeker.period"], v["extremum_seeker.cost_window"]
    if period <= window:
        raise ConfigError(
            f"parameter 'extremum_seeker.period': L = {period} must exceed the cost window N = {window} (§3.2)")
    low, high = v["extremum_seeker.delta_hat_min"], v["extremum_seeker.delta_hat_max"]
    if low >= high:
        raise ConfigError(f"parameter 'extremum_seeker.delta_hat_min': {low} must be below delta_hat_max {high}")
    start_time = v["extremum_seeker.start_time"]
    start_step = -1 if start_time < 0 else int(round(start_time / v["sample_time"]))
    initial = v["extremum_seeker.delta_hat_initial"]
    if not low <= initial <= high:
        raise ConfigError(f"parameter 'extremum_seeker.delta_hat_initial': {initial} lies outside the "
                          f"anti-windup bounds [{low}, {high}] (extremum_seeker.delta_hat_min/max)")
    return ExtremumSeekerConfig(
        amplitude=v["extremum_seeker.amplitude"], period=period, gain=v["extremum_seeker.gain"],
        phase=v["extremum_seeker.phase"], cost_window=window, start_step=start_step,
        delta_hat_initial=initial,
        delta_hat_min=low, delta_hat_max=high, mopp_fill=v["extremum_seeker.mopp_fill"],
        stale_periods=v["extremum_seeker.stale_periods"])


def _assemble(v: Mapping[str, Any]) -> ExperimentConfig:
    if v["controller.estimator_form"] == "current" and v["model"] == "clmoesp":
        raise ConfigError("parameter 'controller.estimator_form': 'current' needs a model without "
                          "feedthrough (D = 0); the clmoesp model has D != 0, use 'predictive'")
    return ExperimentConfig(
        parameters=dict(v), model=v["model"], sample_time=v["sample_time"],
        true_dead_zone=v["true_dead_zone"],
        tilt_limit=v["tilt_limit"], process_noise_std=v["process_noise_std"],
        measurement_noise_std=v["measurement_noise_std"], seed=v["seed"],
        state_weight=v["controller.state_weight"], input_weight=v["controller.input_weight"],
        process_noise_cov=v["controller.process_noise_cov"],
        measurement_noise_cov=v["controller.measurement_noise_cov"],
        estimator_form=v["controller.estimator_form"], kalman_input=v["controller.kalman_input"],
        seeker=build_seeker_config(v), t_end=v["simulation.t_end"])


def default_config_path(name: str = "physical.yaml") -> str:
    """Where the package's own ``config/<name>`` is: the source tree (editable install) or
    ``<prefix>/share/deadzone_es_ros/config`` (pip or colcon install)."""
    import os
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(os.path.dirname(here), "config", name),
                  os.path.join(sys.prefix, "share", "deadzone_es_ros", "config", name)]
    try:  # a colcon install: the ament index knows the prefix
        from ament_index_python.packages import get_package_share_directory

        candidates.append(os.path.join(get_package_share_directory("deadzone_es_ros"), "config", name))
    except Exception:  # noqa: BLE001 - not a ROS install, or the package is not in the index
        pass
    for path in candidates:
        if os.path.isfile(path):
            return path
    raise ConfigError(f"cannot find the package's {name}; give --config FILE")


def load_config(paths: Iterable[str], **overrides: Any) -> ExperimentConfig:
    """Load parameter files, apply non-None overrides (dotted names) and validate."""
    params = load_parameter_files(paths)
    params.update({k: v for k, v in overrides.items() if v is not None})
    return build_config(params)


__all__ = ["ConfigError", "ParameterSpec", "PARAMETERS", "SPECS", "specs_for", "parse_parameter_yaml",
           "load_parameter_files", "check_value", "ExperimentConfig", "ExtremumSeekerConfig",
           "build_config", "build_seeker_config", "default_config_path", "load_config", "replace"]
