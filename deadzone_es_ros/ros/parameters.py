"""ROS parameters of a node, declared from the parameter table (description, range, default).

:func:`declare_node_parameters` declares every parameter a node uses, read-only, with its
descriptor and the table's default, checks each value with the same
:func:`~deadzone_es_ros.core.parameters.check_value` the offline tools use, refuses names
that no node knows (a typo in ``-p`` or a parameter file), and returns the typed
:class:`~deadzone_es_ros.core.config.ExperimentConfig`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.config import ExperimentConfig, build_config
from ..core.errors import ConfigError
from ..core.models import model_presets
from ..core.parameters import RENAMED, SPECS, ParameterSpec, check_value, did_you_mean, specs_for
from .executor import parameter_overrides

_TYPES = {"bool": Parameter.Type.BOOL, "double": Parameter.Type.DOUBLE, "integer": Parameter.Type.INTEGER,
          "string": Parameter.Type.STRING, "double_array": Parameter.Type.DOUBLE_ARRAY}
#: Parameters every rclpy node has.
_ROS_PARAMETERS = {"use_sim_time", "start_type_description_service"}


def descriptor(spec: ParameterSpec, read_only: bool = True) -> ParameterDescriptor:
    """The ROS descriptor of a table entry: description (with choices and default) and range."""
    text = spec.description
    allowed = spec.allowed()
    if allowed:
        text += f" (one of: {', '.join(repr(c) if c == '' else c for c in allowed)})"
    result = ParameterDescriptor(description=text, read_only=read_only)
    low, high = spec.minimum, spec.maximum
    if spec.kind == "double" and low is not None and high is not None and not (math.isinf(low) and math.isinf(high)):
        result.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    elif spec.kind == "integer" and low is not None and high is not None:
        result.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    return result


def _ros_default(spec: ParameterSpec) -> Any:
    return list(spec.default) if spec.kind == "double_array" else spec.default


def _declare(node: Node, spec: ParameterSpec) -> Any:
    """Declare one parameter with its default and return its checked value."""
    try:
        value = node.declare_parameter(spec.name, _ros_default(spec), descriptor(spec)).value
    except (InvalidParameterValueException, InvalidParameterTypeException):
        overrides = parameter_overrides(node)
        value = overrides[spec.name].value if spec.name in overrides else None
        check_value(spec, list(value) if isinstance(value, (list, tuple)) else value)   # the one-line reason
        raise ConfigError(f"parameter '{spec.name}': {value!r} rejected ({spec.kind} expected)") from None
    if spec.kind == "double_array":
        value = list(value)
    return check_value(spec, value)


def unknown_overrides(node: Node) -> list[str]:
    """Parameter names given to this node (``-p``, parameter files) that no node of the
    package declares: typos, or names of another package."""
    known = set(SPECS) | set(RENAMED) | _ROS_PARAMETERS
    return sorted(name for name in parameter_overrides(node) if name not in known
                  and not name.startswith("qos_overrides."))


def declare_node_parameters(node: Node, node_kind: str) -> ExperimentConfig:
    """Declare the parameters of ``node_kind`` and build the typed configuration.

    Every parameter is read-only: a running loop cannot change its model, gains or windows.
    Raises ConfigError for an unknown name or a bad value (the node exits 2 with that line).
    """
    unknown = unknown_overrides(node)
    if unknown:
        raise ConfigError(f"parameter '{unknown[0]}' is unknown{did_you_mean(unknown[0])}"
                          + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else ""))
    values: dict[str, Any] = {}
    overrides = parameter_overrides(node)
    for old, new in RENAMED.items():       # an old parameter file: take the value under its new name
        if old in overrides and new not in overrides:
            overrides[new] = overrides[old]
    # The model's presets replace the table's defaults (a parameter the node is given wins), as in
    # check_parameters offline: `-p plant.model:=clmoesp` alone gives the clmoesp experiment. The
    # seeker does not declare plant.model but reads it from the same parameter file / overrides.
    model = overrides["plant.model"].value if "plant.model" in overrides else SPECS["plant.model"].default
    presets = model_presets(model)
    specs = tuple(replace(spec, default=presets[spec.name]) if spec.name in presets else spec
                  for spec in specs_for(node_kind))
    for spec in specs:
        values[spec.name] = _declare(node, spec)
    checked = {spec.name: spec for spec in specs}

    def on_set(params):
        for param in params:
            spec = checked.get(param.name)
            if spec is None:
                continue
            try:
                check_value(spec, list(param.value) if spec.kind == "double_array" else param.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return build_config(values)


def parameter_help(node_kind: str) -> str:
    """``--help`` text of a node: each parameter with its default and description."""
    from ..io.parameter_files import yaml_value

    lines = [f"usage: ros2 run deadzone_es_ros {node_kind} [--ros-args --params-file FILE -p NAME:=VALUE ...]",
             "", "parameters (name = default: description):"]
    for spec in specs_for(node_kind):
        lines.append(f"  {spec.name} = {yaml_value(spec.default)}: {descriptor(spec).description}")
    return "\n".join(lines)
